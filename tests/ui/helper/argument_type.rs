use phasespace::prelude::*;

#[constraint::helper]
fn sq(s: f64) -> f64 {
    s * s
}

#[constraint]
fn f(a: Vec3, b: Vec3) -> f64 {
    sq(a - b)
}

fn main() {}
