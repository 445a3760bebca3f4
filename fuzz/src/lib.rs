//! What every parser of outside input must guarantee, shared by the fuzz targets.

/// Accepted motion is finite in every value the washout reads.
pub fn assert_finite(motion: &ipc::AircraftMotion) {
    let values = motion
        .specific_force_body_mps2
        .iter()
        .chain(&motion.angular_velocity_body_rad_s);
    for value in values {
        assert!(value.is_finite(), "accepted a non-finite value: {motion:?}");
    }
}
