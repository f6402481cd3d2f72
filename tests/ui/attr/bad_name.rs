use phasespace::prelude::*;

#[constraint(name = "Bend 4")]
fn bend(a: Vec3, b: Vec3) -> f64 {
    (a - b).norm()
}

fn main() {}
