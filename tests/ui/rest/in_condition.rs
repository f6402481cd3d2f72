use phasespace::prelude::*;

#[constraint]
fn slack(a: Vec3, b: Vec3, #[rest] r: f64) -> f64 {
    let l = (a - b).norm();
    if l > r {
        l - r
    } else {
        0.5 * l - r
    }
}

fn main() {}
