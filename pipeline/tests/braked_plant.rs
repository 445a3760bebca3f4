//! The plant stage of `serve` on its brakes with the payload's centre of mass
//! off the axis (issue: 0.5 m off went non-finite within 75 ms), and a config
//! whose payload the brakes cannot hold refused at load.

use ipc::LegFeedback;
use ipc::transport::{InProcess, Subscribe, Transport};
use pipeline::LoadedConfig;
use pipeline::clock::Stop;
use pipeline::peers::PeerStates;
use pipeline::serve::{LoopContext, Periodic, PlantLoop};

const CENTRE: &str = "centre_of_mass_m = [0.0, 0.0, -0.25]";

/// The reference config with the payload's centre of mass at `centre_m`.
fn with_centre(centre_m: [f64; 3]) -> anyhow::Result<LoadedConfig> {
    let text = platform::REFERENCE_HEXAPOD_TOML;
    assert!(text.contains(CENTRE));
    let text = text.replace(CENTRE, &format!("centre_of_mass_m = {:?}", centre_m));
    pipeline::config::load_text(&text, "the test config")
}

#[test]
fn serve_s_plant_holds_an_off_axis_payload_on_its_brakes_for_5_s() {
    for centre in [
        [0.5, 0.0, -0.25],
        [0.0, 0.5, -0.25],
        [-0.5, 0.0, -0.25],
        [0.0, -0.5, -0.25],
        [0.5, 0.5, -0.25],
        [-0.35, 0.35, -0.25],
    ] {
        let config = with_centre(centre).expect("an off-axis payload loads");
        let transport = InProcess::new();
        let peers = PeerStates::new();
        let context = LoopContext {
            transport: &transport,
            config: &config,
            peers: peers.clone(),
            input_timeout_s: 0.5,
        };
        let mut feedback = transport.subscriber::<LegFeedback>().expect("subscriber");
        // No controller: the plant sits at neutral on its brakes, as `serve`
        // starts it.
        let mut plant = PlantLoop::new(&context).expect("plant");
        let neutral = config.model.legs(&platform::Pose::zeros()).lengths_m;
        let [min_m, max_m] = config.model.stroke_m();
        let mut out = Vec::new();
        let mut largest_offset_m: f64 = 0.0;
        let mut readings = 0;
        for tick in 0..5000 {
            let now_s = f64::from(tick) * 1e-3;
            if let Err(error) = plant.tick(now_s, Stop::No, &mut out) {
                panic!("{centre:?} at {now_s} s: {error:#}");
            }
            while let Some(reading) = feedback.receive().expect("receive") {
                readings += 1;
                for (leg, length) in reading.leg_length_m.iter().enumerate() {
                    assert!(
                        length.is_finite() && (min_m..=max_m).contains(length),
                        "{centre:?} at {now_s} s: leg {} = {length}",
                        leg + 1
                    );
                    largest_offset_m = largest_offset_m.max((length - neutral[leg]).abs());
                }
            }
        }
        assert!(readings >= 5000, "{readings}");
        // The brakes give under the static load by at most F / k = 2e-5 m.
        assert!(
            largest_offset_m < 3e-5,
            "{centre:?}: legs moved {largest_offset_m:.3e} m"
        );
    }
}

#[test]
fn a_payload_the_brakes_cannot_hold_is_refused_at_load_naming_the_key() {
    // The static-load check alone accepts 3 m off the axis for this payload.
    let error = with_centre([3.0, 0.0, -0.25]).err().expect("refused");
    let text = format!("{error:#}");
    assert!(
        text.contains("invalid config the test config")
            && text.contains("`payload.centre_of_mass_m` = [3.0, 0.0, -0.25] is out of range")
            && text.contains("expected a centre of mass at most 2.4")
            && text.contains("m off the axis in this direction"),
        "{text}"
    );
}
