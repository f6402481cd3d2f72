use phasespace::prelude::*;

#[constraint]
fn f(a: Vec3, b: Vec3) -> f64 {
    let mut d = a - b;
    d.norm()
}

fn main() {}
