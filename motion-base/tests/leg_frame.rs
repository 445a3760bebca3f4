//! DIY leg-length frames against hand-worked bytes.

use motion_base::leg_frame::{FrameFormat, LegFrameConfig, LegFrameError};

fn binary() -> LegFrameConfig {
    LegFrameConfig {
        format: FrameFormat::Binary {
            header: vec![0xff, 0xff],
            big_endian: true,
            terminator: vec![b'\r', b'\n'],
        },
        stroke_m: [1.6, 2.4],
        full_scale: 4095,
    }
}

#[test]
fn binary_frames_are_header_six_counts_terminator() {
    let config = binary();
    config.validate().expect("valid");
    let mut out = Vec::new();
    // Shortest, longest, middle (2047.5 rounds to 2048), a quarter, beyond both ends.
    config
        .encode(&[1.6, 2.4, 2.0, 1.8, 1.0, 3.0], &mut out)
        .expect("encodes");
    assert_eq!(
        out,
        [
            0xff, 0xff, 0x00, 0x00, 0x0f, 0xff, 0x08, 0x00, 0x04, 0x00, 0x00, 0x00, 0x0f, 0xff,
            b'\r', b'\n'
        ]
    );
    // 1.8 m is a quarter of the stroke: 1023.75 rounds to 1024 = 0x0400.
    assert_eq!(config.counts(1.8), 1024);
}

#[test]
fn little_endian_and_ascii_frames() {
    let little = LegFrameConfig {
        format: FrameFormat::Binary {
            header: vec![b'X'],
            big_endian: false,
            terminator: vec![],
        },
        ..binary()
    };
    let mut out = Vec::new();
    little.encode(&[2.4; 6], &mut out).expect("encodes");
    assert_eq!(&out[..3], &[b'X', 0xff, 0x0f]);
    assert_eq!(out.len(), 13);

    let ascii = LegFrameConfig {
        format: FrameFormat::Ascii {
            prefix: "<".into(),
            separator: ",".into(),
            suffix: ">\n".into(),
        },
        full_scale: 1000,
        ..binary()
    };
    let mut out = Vec::new();
    ascii
        .encode(&[1.6, 1.8, 2.0, 2.2, 2.4, 2.0], &mut out)
        .expect("encodes");
    assert_eq!(
        String::from_utf8(out).expect("text"),
        "<0,250,500,750,1000,500>\n"
    );
}

#[test]
fn configs_read_from_toml() {
    let text = r#"
        stroke_m = [1.6, 2.4]
        full_scale = 4095
        [frame]
        format = "binary"
        header = [255, 255]
        big_endian = true
        terminator = [13, 10]
    "#;
    let config: LegFrameConfig = toml::from_str(text).expect("parses");
    assert_eq!(config, binary());
    let misspelt = text.replace("full_scale", "fullscale");
    let error = toml::from_str::<LegFrameConfig>(&misspelt).unwrap_err();
    assert!(error.to_string().contains("fullscale"), "{error}");
}

#[test]
fn bad_configs_and_lengths_are_errors() {
    let mut config = binary();
    config.stroke_m = [2.4, 1.6];
    assert_eq!(config.validate(), Err(LegFrameError::Stroke([2.4, 1.6])));
    let mut out = Vec::new();
    let error = binary()
        .encode(&[1.8, 1.8, f64::NAN, 1.8, 1.8, 1.8], &mut out)
        .unwrap_err();
    assert!(error.to_string().contains("leg 3"), "{error}");
    assert!(out.is_empty(), "nothing written for a bad frame");
}
