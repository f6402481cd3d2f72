use phasespace::prelude::*;

#[constraint]
fn f(a: Vec3, b: Vec3) -> f64 {
    let sq = |x: f64| x * x;
    sq(a.x - b.x)
}

fn main() {}
