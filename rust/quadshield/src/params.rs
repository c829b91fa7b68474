//! Physical parameters of one quadrotor (DESIGN.md §1).

use crate::error::{non_negative, positive, Error, Result};

/// Physical parameters of one vehicle. SI units; the inertia is diagonal in the body frame B.
///
/// Motor layout (body frame, `+` configuration): motor 1 on +x, 2 on +y, 3 on −x, 4 on −y, so that
/// `τ = [[0, ℓkT, 0, −ℓkT], [−ℓkT, 0, ℓkT, 0], [km, −km, km, −km]] u`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadParams {
    /// Mass m (kg).
    pub mass: f64,
    /// Arm length ℓ from the centre of mass to a motor (m).
    pub arm_length: f64,
    /// Thrust coefficient kT: thrust of a motor is kT·u_i (N per unit input).
    pub k_thrust: f64,
    /// Drag-moment coefficient km: yaw moment of a motor is ±km·u_i (N·m per unit input).
    pub k_moment: f64,
    /// Diagonal of the inertia J in B (kg·m²).
    pub inertia: [f64; 3],
    /// Gravitational acceleration g (m/s²), along −z of the world frame N.
    pub gravity: f64,
    /// Lower motor limit u_min (per motor, in input units; N when kT = 1).
    pub motor_min: f64,
    /// Upper motor limit u_max.
    pub motor_max: f64,
}

impl Default for QuadParams {
    /// The paper's vehicle with the reference implementation's motor limits 0.2·mg ≤ u_i ≤ 0.6·mg.
    fn default() -> Self {
        QuadParams {
            mass: 0.5,
            arm_length: 0.175,
            k_thrust: 1.0,
            k_moment: 0.0245,
            inertia: [0.0023, 0.0023, 0.004],
            gravity: 9.81,
            motor_min: 0.0,
            motor_max: 0.0,
        }
        .with_paper_motor_limits()
    }
}

impl QuadParams {
    /// Checks every field; the error names the offending field.
    pub fn validate(&self) -> Result<()> {
        self.validate_physical()?;
        non_negative("motor_min", self.motor_min)?;
        positive("motor_max", self.motor_max)?;
        if self.motor_min >= self.motor_max {
            return Err(Error::invalid(
                "motor_min",
                format!(
                    "must be below motor_max ({} >= {})",
                    self.motor_min, self.motor_max
                ),
            ));
        }
        Ok(())
    }

    /// Checks every field but the motor limits.
    pub fn validate_physical(&self) -> Result<()> {
        positive("mass", self.mass)?;
        positive("arm_length", self.arm_length)?;
        positive("k_thrust", self.k_thrust)?;
        non_negative("k_moment", self.k_moment)?;
        for (i, &j) in self.inertia.iter().enumerate() {
            positive(&format!("inertia[{i}]"), j)?;
        }
        non_negative("gravity", self.gravity)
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
