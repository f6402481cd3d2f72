//! Energy accounting: `E = T + V_g + V_e` with kinetic energy
//! `T = Σ ½ mᵢ |vᵢ|²`, gravitational potential `V_g = −Σ mᵢ g·xᵢ` and
//! elastic potential `V_e` (springs `ks/2 (|l| − r)²`, energy forces
//! `ks/2 C·C`, mouse springs). Dissipative forces (drag, damping) store none.

/// The energy of a system, by account (J).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Energy {
    /// `Σ ½ mᵢ |vᵢ|²`.
    pub kinetic: f64,
    /// `−Σ mᵢ g·xᵢ`.
    pub gravitational: f64,
    /// Springs, energy forces and mouse springs.
    pub elastic: f64,
}

impl Energy {
    /// Potential energy, gravitational plus elastic.
    pub fn potential(&self) -> f64 {
        self.gravitational + self.elastic
    }

    /// Total mechanical energy.
    pub fn total(&self) -> f64 {
        self.kinetic + self.potential()
    }
}
