use phasespace::prelude::*;

#[constraint]
fn f(a: Vec3, b: Vec3) -> f64 {
    a.dot() + b.x.powf()
}

fn main() {}
