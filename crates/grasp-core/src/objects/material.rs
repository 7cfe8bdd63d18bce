//! Surface and bulk material of an object.

use serde::{Deserialize, Serialize};

use super::shape::GeometryError;

/// Density, friction and restitution of an object's material.
///
/// Friction is the Coulomb coefficient against the gripper pads and the table as a single
/// combined value (the physics engine decides how to combine it with the other body's);
/// restitution is the bounce coefficient in `[0, 1]`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Material {
    /// Preset or user name, for reports.
    pub name: String,
    /// Density in kg/m^3 of a solid body of this material.
    pub density: f64,
    /// Coulomb friction coefficient (dimensionless, >= 0).
    pub friction: f64,
    /// Coefficient of restitution in `[0, 1]`.
    pub restitution: f64,
}

impl Material {
    /// A material from its figures, checked by [`Material::validate`].
    pub fn new(
        name: impl Into<String>,
        density: f64,
        friction: f64,
        restitution: f64,
    ) -> Result<Self, GeometryError> {
        let m = Self {
            name: name.into(),
            density,
            friction,
            restitution,
        };
        m.validate()?;
        Ok(m)
    }

    /// Checks the figures are physical: positive finite density, finite non-negative friction,
    /// restitution within `[0, 1]`.
    pub fn validate(&self) -> Result<(), GeometryError> {
        let bad = |what: &'static str, value: f64| GeometryError::InvalidParameter {
            what,
            value,
            reason: "out of the physical range",
        };
        if !(self.density.is_finite() && self.density > 0.0) {
            return Err(bad("material density", self.density));
        }
        if !(self.friction.is_finite() && self.friction >= 0.0) {
            return Err(bad("material friction", self.friction));
        }
        if !(0.0..=1.0).contains(&self.restitution) {
            return Err(bad("material restitution", self.restitution));
        }
        Ok(())
    }

    fn preset(name: &str, density: f64, friction: f64, restitution: f64) -> Self {
        Self {
            name: name.to_owned(),
            density,
            friction,
            restitution,
        }
    }

    /// Hard plastic (ABS / polypropylene), 1050 kg/m^3.
    pub fn plastic() -> Self {
        Self::preset("plastic", 1050.0, 0.4, 0.3)
    }

    /// Dry hardwood-like wood (beech / maple), 700 kg/m^3.
    pub fn wood() -> Self {
        Self::preset("wood", 700.0, 0.5, 0.3)
    }

    /// Cardboard and paper (book pages, packaging), 700 kg/m^3 for the solid board.
    pub fn cardboard() -> Self {
        Self::preset("cardboard", 700.0, 0.5, 0.1)
    }

    /// Soda-lime glass, 2500 kg/m^3.
    pub fn glass() -> Self {
        Self::preset("glass", 2500.0, 0.3, 0.2)
    }

    /// Glazed ceramic (mugs, bowls), 2400 kg/m^3.
    pub fn ceramic() -> Self {
        Self::preset("ceramic", 2400.0, 0.35, 0.2)
    }

    /// Rubber (balls, grips), 1100 kg/m^3.
    pub fn rubber() -> Self {
        Self::preset("rubber", 1100.0, 0.9, 0.7)
    }

    /// Aluminium (cans) and similar sheet metal, 2700 kg/m^3.
    pub fn metal() -> Self {
        Self::preset("metal", 2700.0, 0.3, 0.2)
    }

    /// All presets, in a stable order.
    pub fn presets() -> Vec<Self> {
        vec![
            Self::plastic(),
            Self::wood(),
            Self::cardboard(),
            Self::glass(),
            Self::ceramic(),
            Self::rubber(),
            Self::metal(),
        ]
    }

    /// A preset by name (case-insensitive), `None` if there is none.
    pub fn by_name(name: &str) -> Option<Self> {
        Self::presets()
            .into_iter()
            .find(|m| m.name.eq_ignore_ascii_case(name))
    }

    /// The same surface (friction, restitution) with another density; used where an object's
    /// documented mass fixes its effective density (a filled bottle is not solid plastic).
    pub fn with_density(&self, density: f64) -> Self {
        Self {
            density,
            ..self.clone()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_are_valid_and_found_by_name() {
        for m in Material::presets() {
            m.validate().expect("preset is physical");
            assert_eq!(Material::by_name(&m.name.to_uppercase()), Some(m.clone()));
        }
        assert!(Material::by_name("unobtainium").is_none());
    }

    #[test]
    fn unphysical_figures_are_rejected() {
        assert!(Material::new("x", 0.0, 0.5, 0.5).is_err());
        assert!(Material::new("x", f64::NAN, 0.5, 0.5).is_err());
        assert!(Material::new("x", 1000.0, -0.1, 0.5).is_err());
        assert!(Material::new("x", 1000.0, 0.5, 1.5).is_err());
        assert!(Material::new("x", 1000.0, 0.5, f64::NAN).is_err());
        assert!(Material::new("x", 1000.0, 0.5, 0.5).is_ok());
    }
}
