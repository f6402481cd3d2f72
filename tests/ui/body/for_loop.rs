use phasespace::prelude::*;

#[constraint]
fn chain(a: Vec3, b: Vec3) -> f64 {
    let mut s = 0.0;
    for k in 0..3 {
        s += a[k] - b[k];
    }
    s
}

fn main() {}
