//! The four design parameters of the 2-DOF RR arm.

use serde::{Deserialize, Serialize};

/// One candidate design: link lengths and link masses.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[repr(C)]
pub struct Design {
    /// Length of link 1, m.
    pub l1: f64,
    /// Length of link 2, m.
    pub l2: f64,
    /// Mass of link 1, kg.
    pub m1: f64,
    /// Mass of link 2, kg.
    pub m2: f64,
}

/// The names and units of the design parameters, in vector order.
pub const PARAMETERS: [(&str, &str); 4] = [("l1", "m"), ("l2", "m"), ("m1", "kg"), ("m2", "kg")];

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum DesignError {
    #[error("{text:?}: a design is four comma-separated numbers l1,l2,m1,m2 (m, m, kg, kg), e.g. 0.4,0.4,2,2 (in {source_name})")]
    Shape { text: String, source_name: String },
    #[error("{name} = {text:?}: not a number (in {source_name})")]
    NotANumber {
        name: &'static str,
        text: String,
        source_name: String,
    },
    #[error("{name} = {value} {unit}: a link {what} must be a positive finite number (in {source_name})")]
    NotPositive {
        name: &'static str,
        value: f64,
        unit: &'static str,
        what: &'static str,
        source_name: String,
    },
}

impl Design {
    pub fn new(l1: f64, l2: f64, m1: f64, m2: f64) -> Self {
        Design { l1, l2, m1, m2 }
    }

    pub fn to_array(self) -> [f64; 4] {
        [self.l1, self.l2, self.m1, self.m2]
    }

    pub fn from_array(v: [f64; 4]) -> Self {
        Design {
            l1: v[0],
            l2: v[1],
            m1: v[2],
            m2: v[3],
        }
    }

    /// Parses `l1,l2,m1,m2` as given on a command line; `source_name` names
    /// the flag in error messages (e.g. `--design`).
    pub fn parse(text: &str, source_name: &str) -> Result<Self, DesignError> {
        let parts: Vec<&str> = text.split(',').map(str::trim).collect();
        if parts.len() != 4 {
            return Err(DesignError::Shape {
                text: text.to_string(),
                source_name: source_name.to_string(),
            });
        }
        let mut values = [0.0; 4];
        for (i, part) in parts.iter().enumerate() {
            values[i] = part.parse::<f64>().map_err(|_| DesignError::NotANumber {
                name: PARAMETERS[i].0,
                text: part.to_string(),
                source_name: source_name.to_string(),
            })?;
        }
        let design = Design::from_array(values);
        design.check_physical(source_name)?;
        Ok(design)
    }

    /// Every length and mass must be positive and finite for the model to
    /// mean anything (a zero-mass link makes the mass matrix singular).
    pub fn check_physical(&self, source_name: &str) -> Result<(), DesignError> {
        for (i, value) in self.to_array().into_iter().enumerate() {
            if !(value.is_finite() && value > 0.0) {
                let (name, unit) = PARAMETERS[i];
                return Err(DesignError::NotPositive {
                    name,
                    value,
                    unit,
                    what: if i < 2 { "length" } else { "mass" },
                    source_name: source_name.to_string(),
                });
            }
        }
        Ok(())
    }
}

impl std::fmt::Display for Design {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "l1 = {:.6} m, l2 = {:.6} m, m1 = {:.6} kg, m2 = {:.6} kg",
            self.l1, self.l2, self.m1, self.m2
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_four_numbers_in_parameter_order() {
        let d = Design::parse("0.4, 0.3,2,2.5", "--design").unwrap();
        assert_eq!(d, Design::new(0.4, 0.3, 2.0, 2.5));
    }

    #[test]
    fn refuses_a_negative_mass_naming_field_value_and_flag() {
        let e = Design::parse("0.4,0.4,-2,2", "--design").unwrap_err().to_string();
        assert!(e.contains("m1 = -2 kg") && e.contains("--design"), "{e}");
    }

    #[test]
    fn refuses_nan_zero_and_wrong_count() {
        assert!(Design::parse("0.4,NaN,2,2", "--actual")
            .unwrap_err()
            .to_string()
            .contains("l2 = NaN"));
        assert!(Design::parse("0,0.4,2,2", "--design").is_err());
        assert!(Design::parse("0.4,0.4,2", "--design").is_err());
        assert!(Design::parse("0.4,x,2,2", "--design")
            .unwrap_err()
            .to_string()
            .contains("l2 = \"x\""));
    }
}
