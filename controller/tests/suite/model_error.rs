//! The paper's experiment with the plant's payload off the controller's model:
//! FDORTS-M against the paper's CTCRTS.

use controller::experiment::{PaperExperiment, RunSummary, Start};
use controller::{ControllerConfig, Scheme};

use crate::support::reference;

fn run(scheme: Scheme, config: &ControllerConfig, mass_error: f64) -> RunSummary {
    let experiment = PaperExperiment {
        start: Start::OnReference,
        mass_error,
        ..PaperExperiment::default()
    };
    experiment
        .run(scheme.name(), &reference(), config, scheme.features())
        .expect("runs")
        .summary()
}

/// With the plant 10% heavier or lighter and the paper's 100 N on leg 1,
/// FDORTS-M keeps every demand within the 2000 N limit and tracks at most 0.7
/// times CTCRTS's 1-3 s error in x, y and z, whether CTCRTS has the paper's
/// observer gains or FDORTS-M's faster ones.
#[test]
fn fdorts_m_stays_within_the_limit_and_beats_ctcrts_under_a_ten_percent_mass_error() {
    let paper = ControllerConfig::default();
    let mut faster = paper;
    faster.velocity_observer.gd = paper.fdorts_m.gd;
    faster.velocity_observer.gp = paper.fdorts_m.gp;
    faster.disturbance_observer.sigma = paper.fdorts_m.sigma;
    faster.disturbance_observer.gamma = paper.fdorts_m.gamma;
    for mass_error in [0.1, -0.1] {
        let own = run(Scheme::FdoRtsMass, &paper, mass_error);
        assert!(!own.diverged, "mass error {mass_error}: diverged");
        assert!(
            own.max_abs_demanded_force_n <= 2000.0,
            "mass error {mass_error}: demanded {} N",
            own.max_abs_demanded_force_n
        );
        assert_eq!(own.saturated_fraction, 0.0, "mass error {mass_error}");
        let mine = own.windows["1-3"].rms_error_m;
        for (label, config) in [("paper's gains", &paper), ("faster gains", &faster)] {
            let baseline = run(Scheme::CtcRts, config, mass_error).windows["1-3"].rms_error_m;
            let ratios = [
                mine.x / baseline.x,
                mine.y / baseline.y,
                mine.z / baseline.z,
            ];
            eprintln!("mass error {mass_error}, CTCRTS with the {label}: ratios {ratios:.3?}");
            assert!(
                ratios.iter().all(|ratio| *ratio <= 0.7),
                "mass error {mass_error}, CTCRTS with the {label}: FDORTS-M / CTCRTS = {ratios:?}"
            );
        }
    }
}
