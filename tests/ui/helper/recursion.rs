use phasespace::prelude::*;

#[constraint::helper]
fn fact(s: f64) -> f64 {
    if s < 1.0 { 1.0 } else { s * fact(s - 1.0) }
}

#[constraint]
fn f(a: Vec3, b: Vec3) -> f64 {
    fact((a - b).x)
}

fn main() {}
