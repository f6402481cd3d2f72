use phasespace::prelude::*;

#[constraint]
fn f(a: Vec3, b: Vec3) {
    (a - b).norm();
}

fn main() {}
