//! DIY leg-length frames against hand-worked bytes.

use motion_base::leg_frame::{FrameFormat, LegFrameConfig, LegFrameError};

fn binary() -> LegFrameConfig {
    LegFrameConfig {
        format: FrameFormat::Binary {
            header: vec![0xff, 0xff],
            big_endian: true,
            terminator: vec![b'\r', b'\n'],
        },
        stroke_m: Some([1.6, 2.4]),
        arm_angles_deg: None,
        full_scale: 4095,
        bits: 16,
        invert: [false; 6],
        order: [1, 2, 3, 4, 5, 6],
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
            digits: 0,
            hex: false,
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
    config.stroke_m = Some([2.4, 1.6]);
    assert_eq!(config.validate(), Err(LegFrameError::Stroke([2.4, 1.6])));
    let mut out = Vec::new();
    let error = binary()
        .encode(&[1.8, 1.8, f64::NAN, 1.8, 1.8, 1.8], &mut out)
        .unwrap_err();
    assert!(error.to_string().contains("leg 3"), "{error}");
    assert!(out.is_empty(), "nothing written for a bad frame");
}

/// Widths other than 16 bits, by hand: 8 bits in one byte, 10 and 12 in two,
/// 24 in three, big- or little-endian.
#[test]
fn eight_ten_twelve_and_twenty_four_bit_values() {
    let frame = |bits: u8, full_scale: u32, big_endian: bool| LegFrameConfig {
        format: FrameFormat::Binary {
            header: vec![b'S'],
            big_endian,
            terminator: vec![b'E'],
        },
        full_scale,
        bits,
        ..binary()
    };
    // Shortest, longest, the middle, a quarter, and beyond both ends.
    let lengths = [1.6, 2.4, 2.0, 1.8, 1.0, 3.0];
    let mut out = Vec::new();
    let eight = frame(8, 255, true);
    eight.validate().expect("valid");
    eight.encode(&lengths, &mut out).expect("encodes");
    // 127.5 rounds to 128 = 0x80; 63.75 to 64 = 0x40.
    assert_eq!(out, [b'S', 0x00, 0xff, 0x80, 0x40, 0x00, 0xff, b'E']);

    out.clear();
    frame(10, 1023, true)
        .encode(&lengths, &mut out)
        .expect("encodes");
    // 511.5 -> 512 = 0x0200, 255.75 -> 256 = 0x0100, 1023 = 0x03ff.
    assert_eq!(
        out,
        [
            b'S', 0x00, 0x00, 0x03, 0xff, 0x02, 0x00, 0x01, 0x00, 0x00, 0x00, 0x03, 0xff, b'E'
        ]
    );

    out.clear();
    frame(24, 0xff_ffff, false)
        .encode(&lengths, &mut out)
        .expect("encodes");
    // 8388607.5 -> 8388608 = 0x800000, little-endian 00 00 80; a quarter,
    // 4194303.75 -> 4194304 = 0x400000.
    assert_eq!(
        out,
        [
            b'S', 0x00, 0x00, 0x00, 0xff, 0xff, 0xff, 0x00, 0x00, 0x80, 0x00, 0x00, 0x40, 0x00,
            0x00, 0x00, 0xff, 0xff, 0xff, b'E'
        ]
    );
}

/// A leg order and inverted legs, as a controller wired differently expects:
/// leg 2 first, then legs 1, 3 to 6, with legs 1 and 6 counting down.
#[test]
fn order_and_inversion_follow_the_wiring() {
    let config = LegFrameConfig {
        format: FrameFormat::Ascii {
            prefix: "A".into(),
            separator: "".into(),
            suffix: "Z".into(),
            digits: 3,
            hex: true,
        },
        full_scale: 4095,
        bits: 12,
        invert: [true, false, false, false, false, true],
        order: [2, 1, 3, 4, 5, 6],
        ..binary()
    };
    config.validate().expect("valid");
    let mut out = Vec::new();
    config
        .encode(&[1.6, 2.4, 2.0, 1.8, 2.2, 2.4], &mut out)
        .expect("encodes");
    // Leg 2 (longest) FFF; leg 1 shortest, inverted, FFF; leg 3 middle 800;
    // leg 4 a quarter 400; leg 5 three quarters (3071.25 -> 3071 = BFF);
    // leg 6 longest, inverted, 000. Three hex digits each, no separator.
    assert_eq!(
        String::from_utf8(out).expect("text"),
        "AFFFFFF800400BFF000Z"
    );
}

#[test]
fn decimal_text_is_zero_padded_to_its_digits() {
    let config = LegFrameConfig {
        format: FrameFormat::Ascii {
            prefix: "".into(),
            separator: " ".into(),
            suffix: "\r\n".into(),
            digits: 4,
            hex: false,
        },
        full_scale: 1000,
        bits: 10,
        ..binary()
    };
    let mut out = Vec::new();
    config
        .encode(&[1.6, 1.8, 2.0, 2.2, 2.4, 1.61], &mut out)
        .expect("encodes");
    // 0.01 m of 0.8 m is 12.5 counts, rounding to 13.
    assert_eq!(
        String::from_utf8(out).expect("text"),
        "0000 0250 0500 0750 1000 0013\r\n"
    );
}

#[test]
fn widths_orders_and_scales_that_cannot_be_used_are_errors_naming_the_key() {
    let mut config = binary();
    config.bits = 14;
    assert_eq!(config.validate(), Err(LegFrameError::Bits(14)));
    assert!(
        config
            .validate()
            .unwrap_err()
            .to_string()
            .contains("`bits` = 14")
    );
    let mut config = binary();
    config.bits = 8;
    config.full_scale = 4095;
    let error = config.validate().unwrap_err();
    assert_eq!(
        error.to_string(),
        "`full_scale` = 4095: expected 1 to 255 for 8-bit values"
    );
    let mut config = binary();
    config.order = [1, 2, 3, 4, 5, 5];
    assert_eq!(
        config.validate().unwrap_err().to_string(),
        "`order` = [1, 2, 3, 4, 5, 5]: expected each leg 1 to 6 once"
    );
    config.order = [0, 2, 3, 4, 5, 6];
    assert!(config.validate().is_err());
    // Unvalidated, a bad order still encodes without panicking.
    let mut out = Vec::new();
    config.encode(&[2.0; 6], &mut out).expect("encodes");
}

#[test]
fn the_new_keys_read_from_toml() {
    let text = r#"
        stroke_m = [0.0, 0.15]
        full_scale = 1023
        bits = 10
        invert = [false, true, false, true, false, true]
        order = [6, 5, 4, 3, 2, 1]
        [frame]
        format = "ascii"
        prefix = "["
        separator = ";"
        suffix = "]"
        digits = 4
        hex = false
    "#;
    let config: LegFrameConfig = toml::from_str(text).expect("parses");
    config.validate().expect("valid");
    assert_eq!(config.bits, 10);
    assert_eq!(config.order, [6, 5, 4, 3, 2, 1]);
    assert!(config.invert[1] && !config.invert[0]);
}
