use phasespace::prelude::*;

/// The user's own type, with the name the macro would generate.
pub struct Bend {
    pub stiffness: f64,
}

#[constraint]
fn bend(a: Vec3, b: Vec3, c: Vec3) -> f64 {
    (a - b).cross(c - b).norm()
}

fn main() {
    let _ = Bend { stiffness: 1.0 }.stiffness;
}
