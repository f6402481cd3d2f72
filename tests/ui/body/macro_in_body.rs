use phasespace::prelude::*;

#[constraint]
fn f(a: Vec3, b: Vec3) -> f64 {
    dbg!((a - b).norm())
}

fn main() {}
