//! Drag torques on a rotating part: viscous, constant (Coulomb), bearing friction (Palmgren,
//! 4.1), lubricant churning (4.2-4.3).
//!
//! Every model gives the torque opposing rotation as a function of the absolute speed: the
//! value returned by [`DragModel::torque`] has the sign of `w` and is *subtracted* from the
//! port's equation of motion.
//!
//! # Defaults: the thesis's rattle rig (Table 4.1, 70 C oil)
//! - Oil ([`Lubricant`]): ISO VG 68 mineral gear oil, `nu_40 = 68 cSt`, `nu_100 = 8.7 cSt`
//!   (VI about 97), `rho_15 = 880 kg/m^3`, expansion 6.4e-4 /K, at 70 C. The viscosity at the
//!   operating temperature follows Walther's equation as standardised in ASTM D341:
//!   `log10 log10(nu + 0.7) = A - B log10 T` (nu in cSt, T in K) through the two catalogue
//!   points, giving 20.1 cSt at 70 C; density `rho = rho_15 (1 - alpha (T - 15))` = 849 kg/m^3.
//! - Bearing ([`DragModel::Palmgren`]): two SKF 6206 deep-groove ball bearings (30 x 62 x 16 mm,
//!   mean diameter 46 mm, C0 = 11.2 kN) per gear, oil-bath `f0 = 2` (Harris, *Rolling Bearing
//!   Analysis*, table of f0), load term `f1 = z (P0/C0)^y` with `z = 0.0005, y = 0.55` and
//!   10 N radial load per bearing (the 0.93 kg wheel's weight, shared, with margin).
//! - Churning ([`DragModel::Churning`]): the 25-tooth module-4 wheel (pitch radius 50 mm), face
//!   width 15 mm (what a solid steel disc needs to have I_w = 1.16e-3 kg.m^2), 3/10 of the pitch
//!   diameter immersed, 1 litre of oil.
//!
//! At 800 rpm these give 12.4 mN.m per bearing and 28.2 mN.m of churning: bearing friction and
//! churning are of the same size, as the thesis finds (Fig 4.8a).

use crate::error::{check_nonneg, check_positive, check_range, ModelError};
use serde::{Deserialize, Serialize};

/// Standard gravity, for the Froude number of (4.3).
pub const GRAVITY: f64 = 9.806_65;

/// A lubricant, its viscosity and density set by temperature.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct Lubricant {
    /// Kinematic viscosity at 40 C (m^2/s). Default 68e-6 (ISO VG 68).
    pub viscosity_40c: f64,
    /// Kinematic viscosity at 100 C (m^2/s). Default 8.7e-6.
    pub viscosity_100c: f64,
    /// Density at 15 C (kg/m^3). Default 880.
    pub density_15c: f64,
    /// Volumetric thermal expansion coefficient (1/K). Default 6.4e-4.
    pub expansion_coefficient: f64,
    /// Operating temperature (deg C). Default 70 (thesis §4.4).
    pub temperature: f64,
    /// Kinematic viscosity at the operating temperature (m^2/s); overrides the Walther law.
    pub viscosity: Option<f64>,
}

impl Default for Lubricant {
    fn default() -> Self {
        Lubricant {
            viscosity_40c: 68e-6,
            viscosity_100c: 8.7e-6,
            density_15c: 880.0,
            expansion_coefficient: 6.4e-4,
            temperature: 70.0,
            viscosity: None,
        }
    }
}

impl Lubricant {
    /// Kinematic viscosity at the operating temperature (m^2/s), by Walther / ASTM D341 through
    /// the 40 C and 100 C points, unless `viscosity` is given.
    #[must_use]
    pub fn kinematic_viscosity(&self) -> f64 {
        if let Some(nu) = self.viscosity {
            return nu;
        }
        walther_viscosity(self.viscosity_40c, self.viscosity_100c, self.temperature)
    }

    /// Density at the operating temperature (kg/m^3).
    #[must_use]
    pub fn density(&self) -> f64 {
        self.density_15c * (1.0 - self.expansion_coefficient * (self.temperature - 15.0))
    }

    pub fn validate(&self, field: &str) -> Result<(), ModelError> {
        check_positive(&format!("{field}.viscosity_40c"), self.viscosity_40c)?;
        check_range(&format!("{field}.viscosity_100c"), self.viscosity_100c, f64::MIN_POSITIVE, self.viscosity_40c)?;
        check_positive(&format!("{field}.density_15c"), self.density_15c)?;
        check_range(&format!("{field}.expansion_coefficient"), self.expansion_coefficient, 0.0, 2e-3)?;
        check_range(&format!("{field}.temperature"), self.temperature, -40.0, 200.0)?;
        if let Some(nu) = self.viscosity {
            check_positive(&format!("{field}.viscosity"), nu)?;
        }
        Ok(())
    }
}

/// Walther / ASTM D341 viscosity-temperature law through (40 C, nu40) and (100 C, nu100).
///
/// `log10 log10(nu + 0.7) = A - B log10(T)`, nu in cSt, T in kelvin. Inputs and output in m^2/s,
/// temperature in deg C.
#[must_use]
pub fn walther_viscosity(nu40: f64, nu100: f64, temperature_c: f64) -> f64 {
    let z = |nu_si: f64| (nu_si * 1e6 + 0.7).log10().log10();
    let (t1, t2) = ((40.0f64 + 273.15).log10(), (100.0f64 + 273.15).log10());
    let b = (z(nu40) - z(nu100)) / (t2 - t1);
    let a = z(nu40) + b * t1;
    let zt = a - b * (temperature_c + 273.15).log10();
    (10f64.powf(10f64.powf(zt)) - 0.7) * 1e-6
}

fn default_smoothing() -> f64 {
    0.1
}

/// A drag law. The torque returned by [`DragModel::torque`] is the drag magnitude with the sign
/// of the speed (it is subtracted from the port's equation).
///
/// Magnitudes that do not vanish at rest (Coulomb, Palmgren) or whose slope is infinite there
/// (churning, ~|w|^0.59) are replaced by a linear ramp for `|w| < smoothing_speed`, so the
/// torque is continuous and Lipschitz through zero speed, which implicit integrators need.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum DragModel {
    /// `T = c w` (N.m.s/rad)
    Viscous { coefficient: f64 },
    /// Constant magnitude `T = T0 sign(w)` (N.m).
    Coulomb {
        torque: f64,
        /// rad/s; default 0.1
        #[serde(default = "default_smoothing")]
        smoothing_speed: f64,
    },
    /// Rolling-bearing friction, Palmgren (4.1); see [`PalmgrenBearing`].
    Palmgren(PalmgrenBearing),
    /// Lubricant churning of a partly immersed gear (4.2-4.3); see [`ChurningGear`].
    Churning(ChurningGear),
}

/// Rolling-bearing friction, Palmgren (4.1): `T = count (M0 + M1)` with
/// `M0 = 1e-7 f0 (nu n)^(2/3) dm^3` for `nu n >= 2000`, `1e-7 f0 2000^(2/3) dm^3` below
/// (nu in cSt, n in rpm, dm in mm, M in N.mm; the catalogue's 160e-7 rounds 2000^(2/3) = 158.7),
/// and `M1 = f1 P1 dm`, `f1 = z (P0/C0)^y`, `P1 = max(3 Fa - 0.1 Fr, Fr)`,
/// `P0 = max(0.6 Fr + 0.5 Fa, Fr)` (deep-groove ball bearing). All defaults: two SKF 6206 in
/// an oil bath at 70 C.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct PalmgrenBearing {
    /// Bearing mean diameter (bore + OD)/2 (m); default 0.046 (6206).
    pub mean_diameter: f64,
    /// Load-independent factor f0 (bearing type and lubrication); default 2 (oil bath).
    pub f0: f64,
    /// Load factor coefficient z of `f1 = z (P0/C0)^y`; default 0.0005.
    pub f1_coefficient: f64,
    /// Exponent y of `f1 = z (P0/C0)^y`; default 0.55.
    pub f1_exponent: f64,
    /// Basic static load rating C0 (N); default 11.2e3 (6206).
    pub static_load_rating: f64,
    /// Radial load per bearing Fr (N); default 10.
    pub radial_load: f64,
    /// Axial load per bearing Fa (N); default 0.
    pub axial_load: f64,
    /// Number of identical bearings on the part; default 2.
    pub count: u32,
    pub oil: Lubricant,
    /// rad/s; default 0.1
    pub smoothing_speed: f64,
}

impl Default for PalmgrenBearing {
    fn default() -> Self {
        PalmgrenBearing {
            mean_diameter: 0.046,
            f0: 2.0,
            f1_coefficient: 0.0005,
            f1_exponent: 0.55,
            static_load_rating: 11.2e3,
            radial_load: 10.0,
            axial_load: 0.0,
            count: 2,
            oil: Lubricant::default(),
            smoothing_speed: default_smoothing(),
        }
    }
}

/// Lubricant churning of a partly immersed gear (4.2-4.3), Changenet & Velex (2007):
/// `T = 0.5 rho w^2 r^3 S_m C_m`, `C_m = 1.36 (h/d)^0.45 (V0/d^3)^0.1 Re^-0.21 Fr^-0.6`,
/// `Re = w r^2 / nu`, `Fr = w^2 r / g`. The thesis prints `Fr = w^2 r / nu`, which is not
/// dimensionless; the source model's `g` is used (and nu is the *kinematic* viscosity).
/// `S_m` is the wetted area: both immersed circular segments of the faces plus the immersed
/// arc of the rim times the face width ([`immersed_area`]).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields, default)]
pub struct ChurningGear {
    /// Pitch radius r (m); default 0.05 (25 teeth, module 4).
    pub pitch_radius: f64,
    /// Face width (m); default 0.015.
    pub face_width: f64,
    /// Immersion depth h (m). If absent, `immersed_fraction x 2 r`.
    pub immersion_depth: Option<f64>,
    /// Immersed fraction of the pitch diameter, used when `immersion_depth` is absent;
    /// default 0.3 (thesis: 3/10 of the gear immersed).
    pub immersed_fraction: f64,
    /// Oil volume V0 (m^3); default 1e-3.
    pub oil_volume: f64,
    pub oil: Lubricant,
    /// rad/s; default 0.1
    pub smoothing_speed: f64,
}

impl Default for ChurningGear {
    fn default() -> Self {
        ChurningGear {
            pitch_radius: 0.05,
            face_width: 0.015,
            immersion_depth: None,
            immersed_fraction: 0.3,
            oil_volume: 1e-3,
            oil: Lubricant::default(),
            smoothing_speed: default_smoothing(),
        }
    }
}

impl PalmgrenBearing {
    /// Friction magnitude at speed `a >= 0` (rad/s), N.m.
    #[must_use]
    pub fn magnitude(&self, a: f64) -> f64 {
        let nu_cst = self.oil.kinematic_viscosity() * 1e6;
        let n_rpm = a * 60.0 / (2.0 * std::f64::consts::PI);
        let dm_mm = self.mean_diameter * 1e3;
        // (4.1) T0: viscous (load-independent) part, constant below nu n = 2000
        let m0 = 1e-7 * self.f0 * (nu_cst * n_rpm).max(2000.0).powf(2.0 / 3.0) * dm_mm.powi(3);
        // (4.1) T1: load-dependent part
        let (fr, fa) = (self.radial_load, self.axial_load);
        let p0 = (0.6 * fr + 0.5 * fa).max(fr);
        let p1 = (3.0 * fa - 0.1 * fr).max(fr);
        let f1 = self.f1_coefficient * (p0 / self.static_load_rating).powf(self.f1_exponent);
        f64::from(self.count) * (m0 + f1 * p1 * dm_mm) * 1e-3
    }

    /// # Errors
    /// `InvalidParameter` naming the field.
    pub fn validate(&self, field: &str) -> Result<(), ModelError> {
        let f = |name: &str| format!("{field}.{name}");
        check_positive(&f("mean_diameter"), self.mean_diameter)?;
        check_nonneg(&f("f0"), self.f0)?;
        check_nonneg(&f("f1_coefficient"), self.f1_coefficient)?;
        check_nonneg(&f("f1_exponent"), self.f1_exponent)?;
        check_positive(&f("static_load_rating"), self.static_load_rating)?;
        check_nonneg(&f("radial_load"), self.radial_load)?;
        check_nonneg(&f("axial_load"), self.axial_load)?;
        check_positive(&f("smoothing_speed"), self.smoothing_speed)?;
        self.oil.validate(&f("oil"))
    }
}

impl ChurningGear {
    /// Immersion depth h (m).
    #[must_use]
    pub fn immersion_depth(&self) -> f64 {
        self.immersion_depth.unwrap_or(self.immersed_fraction * 2.0 * self.pitch_radius)
    }

    /// Churning magnitude at speed `a > 0` (rad/s), N.m.
    #[must_use]
    pub fn magnitude(&self, a: f64) -> f64 {
        let r = self.pitch_radius;
        let d = 2.0 * r;
        let h = self.immersion_depth();
        let nu = self.oil.kinematic_viscosity();
        let s_m = immersed_area(r, self.face_width, h);
        // (4.3) with Re = w r^2 / nu, Fr = w^2 r / g
        let re = a * r * r / nu;
        let fr = a * a * r / GRAVITY;
        let c_m = 1.36 * (h / d).powf(0.45) * (self.oil_volume / d.powi(3)).powf(0.1) * re.powf(-0.21) * fr.powf(-0.6);
        0.5 * self.oil.density() * a * a * r.powi(3) * s_m * c_m // (4.2)
    }

    /// # Errors
    /// `InvalidParameter` naming the field.
    pub fn validate(&self, field: &str) -> Result<(), ModelError> {
        let f = |name: &str| format!("{field}.{name}");
        check_positive(&f("pitch_radius"), self.pitch_radius)?;
        check_positive(&f("face_width"), self.face_width)?;
        match self.immersion_depth {
            Some(h) => {
                check_range(&f("immersion_depth"), h, 0.0, 2.0 * self.pitch_radius)?;
            }
            None => {
                check_range(&f("immersed_fraction"), self.immersed_fraction, 0.0, 1.0)?;
            }
        }
        check_positive(&f("oil_volume"), self.oil_volume)?;
        check_positive(&f("smoothing_speed"), self.smoothing_speed)?;
        self.oil.validate(&f("oil"))
    }
}

/// Magnitude `m(|w|)` made odd in `w`, linear below the smoothing speed.
fn odd_with_ramp(w: f64, ws: f64, magnitude: impl Fn(f64) -> f64) -> f64 {
    let a = w.abs();
    if a >= ws {
        magnitude(a).copysign(w)
    } else {
        magnitude(ws) * w / ws
    }
}

impl DragModel {
    /// Default two SKF 6206 bearings in ISO VG 68 at 70 C.
    #[must_use]
    pub fn default_palmgren() -> Self {
        DragModel::Palmgren(PalmgrenBearing::default())
    }

    /// Default churning of the Table 4.1 wheel, 3/10 immersed in ISO VG 68 at 70 C.
    #[must_use]
    pub fn default_churning() -> Self {
        DragModel::Churning(ChurningGear::default())
    }

    /// Drag torque (N.m) at absolute speed `w` (rad/s), signed like `w`.
    #[must_use]
    pub fn torque(&self, w: f64) -> f64 {
        match self {
            DragModel::Viscous { coefficient } => coefficient * w,
            DragModel::Coulomb { torque, smoothing_speed } => odd_with_ramp(w, *smoothing_speed, |_| *torque),
            DragModel::Palmgren(p) => odd_with_ramp(w, p.smoothing_speed, |a| p.magnitude(a)),
            DragModel::Churning(c) => odd_with_ramp(w, c.smoothing_speed, |a| c.magnitude(a)),
        }
    }

    /// d torque / d w, for Jacobians and linearisation.
    #[must_use]
    pub fn dtorque(&self, w: f64) -> f64 {
        match self {
            DragModel::Viscous { coefficient } => *coefficient,
            _ => {
                let h = 1e-6 * (1.0 + w.abs());
                (self.torque(w + h) - self.torque(w - h)) / (2.0 * h)
            }
        }
    }

    /// Validate parameters; `field` is the path used in errors.
    pub fn validate(&self, field: &str) -> Result<(), ModelError> {
        match self {
            DragModel::Viscous { coefficient } => {
                check_nonneg(&format!("{field}.coefficient"), *coefficient)?;
            }
            DragModel::Coulomb { torque, smoothing_speed } => {
                check_nonneg(&format!("{field}.torque"), *torque)?;
                check_positive(&format!("{field}.smoothing_speed"), *smoothing_speed)?;
            }
            DragModel::Palmgren(p) => p.validate(field)?,
            DragModel::Churning(c) => c.validate(field)?,
        }
        Ok(())
    }
}

/// Wetted area S_m (m^2) of a disc gear of radius `r` and width `b` immersed to depth `h`:
/// two circular segments `r^2 (theta - sin theta cos theta)` plus the rim arc `2 theta r b`,
/// `cos theta = 1 - h/r`.
#[must_use]
pub fn immersed_area(r: f64, b: f64, h: f64) -> f64 {
    let theta = (1.0 - h / r).clamp(-1.0, 1.0).acos();
    2.0 * r * r * (theta - theta.sin() * theta.cos()) + 2.0 * theta * r * b
}

/// Total drag of several models at each speed (N.m), e.g. for Fig 4.8a.
///
/// # Errors
/// The first invalid model's parameter error.
pub fn drag_curve(models: &[DragModel], speeds: &[f64]) -> Result<Vec<Vec<f64>>, ModelError> {
    for (i, m) in models.iter().enumerate() {
        m.validate(&format!("models[{i}]"))?;
    }
    Ok(models.iter().map(|m| speeds.iter().map(|&w| m.torque(w)).collect()).collect())
}
