//! Gas tank and battery.

use crate::spec::{BatterySpec, GasSpec};

/// The gas tank feeding the air bearings and the jets.
#[derive(Clone, Debug)]
pub struct GasTank {
    /// Its description.
    pub spec: GasSpec,
    /// Gas left (kg).
    pub mass: f64,
    /// Gas drawn so far by the jets (kg).
    pub used_by_thrusters: f64,
    /// Gas drawn so far by the air bearings (kg).
    pub used_by_flotation: f64,
    /// Gas lost so far through leaks (kg).
    pub leaked: f64,
}

impl GasTank {
    /// A full tank.
    pub fn new(spec: &GasSpec) -> Self {
        GasTank {
            spec: spec.clone(),
            mass: spec.mass,
            used_by_thrusters: 0.0,
            used_by_flotation: 0.0,
            leaked: 0.0,
        }
    }

    /// Whether any gas is left.
    pub fn has_gas(&self) -> bool {
        self.mass > 0.0
    }

    /// Tank pressure, isothermal: proportional to the gas left (Pa).
    pub fn pressure(&self) -> f64 {
        if self.spec.mass > 0.0 {
            self.spec.full_pressure * self.mass / self.spec.mass
        } else {
            0.0
        }
    }

    /// Draws the given flows (kg/s) for `dt` (s), never below empty; the flows are scaled down
    /// together in the step the tank runs dry.
    pub fn draw(&mut self, thrusters: f64, flotation: f64, leak: f64, dt: f64) {
        let want = (thrusters + flotation + leak) * dt;
        if want <= 0.0 {
            return;
        }
        let k = if want > self.mass {
            self.mass / want
        } else {
            1.0
        };
        self.used_by_thrusters += thrusters * dt * k;
        self.used_by_flotation += flotation * dt * k;
        self.leaked += leak * dt * k;
        self.mass = (self.mass - want * k).max(0.0);
    }
}

/// The battery: energy bookkeeping and a linear voltage curve.
#[derive(Clone, Debug)]
pub struct Battery {
    /// Its description.
    pub spec: BatterySpec,
    /// Energy left (J).
    pub energy: f64,
    /// Power drawn in the last step (W).
    pub load: f64,
}

impl Battery {
    /// A full battery.
    pub fn new(spec: &BatterySpec) -> Self {
        Battery {
            spec: spec.clone(),
            energy: spec.capacity,
            load: 0.0,
        }
    }

    /// State of charge (1).
    pub fn charge(&self) -> f64 {
        (self.energy / self.spec.capacity).clamp(0.0, 1.0)
    }

    /// Whether it can still power the robot.
    pub fn alive(&self) -> bool {
        self.energy > 0.0
    }

    /// Terminal voltage (V); zero once flat.
    pub fn voltage(&self) -> f64 {
        if !self.alive() {
            return 0.0;
        }
        let s = &self.spec;
        s.empty_voltage + (s.full_voltage - s.empty_voltage) * self.charge()
    }

    /// Draws `power` (W) for `dt` (s).
    pub fn draw(&mut self, power: f64, dt: f64) {
        self.load = power;
        self.energy = (self.energy - power * dt).max(0.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tank_runs_dry_without_going_negative() {
        let spec = GasSpec {
            mass: 1e-3,
            full_pressure: 1e7,
            flotation_mass_flow: 1e-3,
            adc_bits: 12,
            adc_full_scale: 1e7,
            grounded_friction: 0.2,
        };
        let mut t = GasTank::new(&spec);
        t.draw(0.0, 1e-3, 0.0, 0.5);
        assert!((t.pressure() - 5e6).abs() < 1e-6);
        t.draw(1e-3, 1e-3, 0.0, 1.0);
        assert_eq!(t.mass, 0.0);
        assert!(!t.has_gas());
        let total = t.used_by_thrusters + t.used_by_flotation + t.leaked;
        assert!((total - 1e-3).abs() < 1e-15);
    }
}
