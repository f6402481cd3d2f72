use phasespace::prelude::*;

#[constraint]
fn f(k: f64) -> f64 {
    k * k
}

fn main() {}
