use phasespace::prelude::*;

#[constraint]
fn f(a: Vec3, b: Vec3) -> f64 {
    match a.x > b.x {
        true => a.x,
        false => b.x,
    }
}

fn main() {}
