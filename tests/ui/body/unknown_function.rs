use phasespace::prelude::*;

#[constraint]
fn f(a: Vec3, b: Vec3) -> f64 {
    hypot(a.x - b.x, a.y - b.y)
}

fn main() {}
