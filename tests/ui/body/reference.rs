use phasespace::prelude::*;

#[constraint]
fn f(a: Vec3, b: Vec3) -> f64 {
    let u = &a;
    u.x - b.x
}

fn main() {}
