//! Physical parameters of one quadrotor: the paper's vehicle by default.

use crate::error::{Error, Result};
use crate::schema::{settings, Range, Settings, SettingsCheck};

/// The paper's mass (kg).
const MASS: f64 = 0.5;
/// The paper's gravity (m/s²).
const GRAVITY: f64 = 9.81;
/// The paper's thrust coefficient.
const K_THRUST: f64 = 1.0;

settings! {
    /// Physical parameters of one vehicle. SI units; the inertia is diagonal in the body frame B.
    ///
    /// Motor layout (body frame, `+` configuration): motor 1 on +x, 2 on +y, 3 on −x, 4 on −y, so
    /// that `τ = [[0, ℓkT, 0, −ℓkT], [−ℓkT, 0, ℓkT, 0], [km, −km, km, −km]] u`. The default is the
    /// paper's vehicle with the reference implementation's motor limits 0.2·mg ≤ u_i ≤ 0.6·mg.
    #[derive(Debug, Clone, Copy, PartialEq)]
    pub struct QuadParams: "params", "parameter" {
        /// Mass m (kg).
        mass: f64 = MASS, range = Range::Positive;
        /// Arm length ℓ from the centre of mass to a motor (m).
        arm_length: f64 = 0.175, range = Range::Positive;
        /// Thrust coefficient kT: the thrust of a motor is kT·u_i (N per input unit).
        k_thrust: f64 = K_THRUST, range = Range::Positive;
        /// Drag-moment coefficient km: the yaw moment of a motor is ±km·u_i (N·m per input unit).
        k_moment: f64 = 0.0245, range = Range::NonNegative;
        /// Diagonal of the inertia J in B (kg·m²).
        inertia: [f64; 3] = [0.0023, 0.0023, 0.004], range = Range::Positive;
        /// Gravitational acceleration g (m/s²), along −z of the world frame N.
        gravity: f64 = GRAVITY, range = Range::NonNegative;
        /// Lower motor limit u_min (input units; N when kT = 1); 0.2·mg/kT unless given.
        motor_min: f64 = 0.2 * (MASS * GRAVITY / K_THRUST), range = Range::NonNegative;
        /// Upper motor limit u_max; 0.6·mg/kT unless given (with motor_min: follows the mass).
        motor_max: f64 = 0.6 * (MASS * GRAVITY / K_THRUST), range = Range::Positive;
    }
}

impl SettingsCheck for QuadParams {
    fn check_fields(&self, prefix: &str) -> Result<()> {
        if self.motor_min >= self.motor_max {
            return Err(Error::invalid(
                format!("{prefix}motor_min"),
                format!(
                    "must be below motor_max ({} >= {})",
                    self.motor_min, self.motor_max
                ),
            ));
        }
        Ok(())
    }

    /// Without motor limits among the keys given, the limits follow the (new) mass: the
    /// physical fields are checked first, so that a bad mass is reported as such.
    fn finish_fields(&mut self, prefix: &str, given: &[&str]) -> Result<()> {
        if given.iter().any(|k| k.starts_with("motor_")) {
            return Ok(());
        }
        self.validate_physical_in(prefix)?;
        *self = self.with_paper_motor_limits();
        Ok(())
    }
}

impl QuadParams {
    /// Checks every field but the motor limits; errors name the keys with `prefix`.
    fn validate_physical_in(&self, prefix: &str) -> Result<()> {
        let with_limits = QuadParams {
            motor_min: 0.0,
            motor_max: 1.0,
            ..*self
        };
        with_limits.validate_in(prefix)
    }

    /// The reference implementation's motor limits for this vehicle: 0.2·mg/kT ≤ u_i ≤ 0.6·mg/kT.
    pub fn with_paper_motor_limits(mut self) -> Self {
        let w = self.mass * self.gravity / self.k_thrust;
        self.motor_min = 0.2 * w;
        self.motor_max = 0.6 * w;
        self
    }

    /// Per-motor input that holds the vehicle in hover: m·g / (4·kT).
    pub fn hover_input(&self) -> f64 {
        self.mass * self.gravity / (4.0 * self.k_thrust)
    }

    /// Maps a normalised action a ∈ [−1, 1] affinely onto [u_min, u_max]. Values are clipped first.
    #[inline]
    pub fn action_to_input(&self, a: f64) -> f64 {
        let a = a.clamp(-1.0, 1.0);
        self.motor_min + 0.5 * (a + 1.0) * (self.motor_max - self.motor_min)
    }

    /// Inverse of [`QuadParams::action_to_input`] (not clipped).
    #[inline]
    pub fn input_to_action(&self, u: f64) -> f64 {
        2.0 * (u - self.motor_min) / (self.motor_max - self.motor_min) - 1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_limits_are_the_paper_limits_of_the_default_mass() {
        let p = QuadParams::default();
        let q = p.with_paper_motor_limits();
        assert_eq!(p.motor_min.to_bits(), q.motor_min.to_bits());
        assert_eq!(p.motor_max.to_bits(), q.motor_max.to_bits());
        assert!(p.validate().is_ok());
    }
}
