use phasespace::prelude::*;

#[constraint]
fn f(a: Vec3, b: Vec3) -> f64 {
    let d = a.x - b.x;
    if d > 0.0 {
        d
    }
}

fn main() {}
