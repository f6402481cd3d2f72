use phasespace::prelude::*;

#[constraint::helper]
fn mixed(u: Vec3, w: Vec3) -> f64 {
    (u * w).x
}

fn main() {}
