//! Corners of two and three planes, and bad input.
//!
//! A particle driven into the corner of two or three planes (by gravity
//! and a push, at an angle) must end inside all of them — `d ≥ −tolerance`
//! for every plane — at rest in the corner, whatever the policy and the
//! integrator. Bad plane parameters get their typed errors.

use phasespace::prelude::*;
use phasespace::sim::collide::{Colliding, ContactSettings, Friction, PlaneCollider, Policy};

/// A force pushing one particle with a constant `f`.
#[derive(Clone)]
struct Push {
    particle: usize,
    f: Vec3,
}

impl Force for Push {
    type Cache = ();
    fn kind(&self) -> &'static str {
        "push"
    }
    fn particles(&self) -> &[usize] {
        std::slice::from_ref(&self.particle)
    }
    fn apply(&self, _ctx: &ForceContext, f: &mut [Vec3]) {
        f[self.particle] += self.f;
    }
}

/// A box corner at the origin: floor `y = 0` and walls `x = 0`, `z = 0`
/// (the first `planes` of them), each with restitution `r`.
fn corner(planes: usize, r: f64, x: Vec3, v: Vec3, push: Vec3) -> ParticleSystem {
    let mut sys = ParticleSystem::new();
    sys.add_particle(1.0, x, v).unwrap();
    sys.add_force(Gravity::earth()).unwrap();
    sys.add_force(Push {
        particle: 0,
        f: push,
    })
    .unwrap();
    for n in [Vec3::y(), Vec3::x(), Vec3::z()].into_iter().take(planes) {
        sys.add_plane(PlaneCollider::new(Vec3::zeros(), n, r).unwrap());
    }
    sys
}

fn check_inside(sys: &ParticleSystem, label: &str) {
    let tol = sys.contact_settings().tolerance;
    for (k, plane) in sys.planes().iter().enumerate() {
        let d = plane.distance(&sys.positions()[0]);
        assert!(d >= -tol, "{label}: behind plane {k} by {:.3e} m", -d);
    }
}

#[test]
fn a_particle_driven_into_a_corner_of_two_or_three_planes_ends_inside_all() {
    for planes in [2, 3] {
        // Into the walls there are (with two planes, no push along z).
        let push = Vec3::new(-3.0, 0.0, if planes == 3 { -2.0 } else { 0.0 });
        for policy in [Policy::Rollback, Policy::Displace] {
            for name in phasespace::integrate::NAMES {
                let label = format!("{planes} planes, {policy:?}, {name}");
                let mut sys = corner(
                    planes,
                    0.5,
                    Vec3::new(0.4, 0.7, 0.3),
                    Vec3::new(-1.0, 0.0, -0.5),
                    push,
                );
                let mut stepper = Colliding::new(by_name(name).unwrap(), policy);
                for _ in 0..4000 {
                    stepper.step(&mut sys, 1e-3).unwrap();
                    check_inside(&sys, &label);
                }
                // The push keeps it in the corner. Rollback brings it to
                // rest there; displacement under a first-order method keeps
                // a micro-bounce of a few g dt² (the method gains about
                // g dt of speed per flight, and displacement does not
                // locate the contact), so it is only required to be close.
                let x = sys.positions()[0];
                let v = sys.velocities()[0];
                let off = if planes == 3 { x.norm() } else { x.xy().norm() };
                let across = if planes == 3 { v.norm() } else { v.xy().norm() };
                let (near, still) = match (policy, stepper.order()) {
                    (Policy::Displace, 1) => (1e-4, 0.1),
                    _ => (1e-6, 1e-6),
                };
                assert!(off < near, "{label}: {off:.3e} m from the corner: {x:?}");
                assert!(across < still, "{label}: still moving: {v:?}");
            }
        }
    }
}

#[test]
fn a_particle_in_a_sixty_degree_wedge_comes_to_rest_at_its_edge() {
    // Two planes through the z axis at ±30° from the vertical.
    let th = 30f64.to_radians();
    let mut sys = ParticleSystem::new();
    sys.add_particle(1.0, Vec3::new(0.2, 1.0, 0.0), Vec3::zeros())
        .unwrap();
    sys.add_force(Gravity::earth()).unwrap();
    for s in [1.0, -1.0] {
        let n = Vec3::new(s * th.cos(), th.sin(), 0.0);
        sys.add_plane(PlaneCollider::new(Vec3::zeros(), n, 0.3).unwrap());
    }
    let mut stepper = Colliding::new(Rk4::new(), Policy::Rollback);
    for _ in 0..10_000 {
        stepper.step(&mut sys, 1e-3).unwrap();
        check_inside(&sys, "wedge");
    }
    let x = sys.positions()[0];
    assert!(x.norm() < 1e-6, "not at the edge of the wedge: {x:?}");
}

#[test]
fn zero_and_non_finite_normals_are_refused() {
    for n in [
        Vec3::zeros(),
        Vec3::new(f64::NAN, 1.0, 0.0),
        Vec3::new(0.0, f64::INFINITY, 0.0),
    ] {
        let err = PlaneCollider::new(Vec3::zeros(), n, 0.5).unwrap_err();
        assert!(matches!(err, SimError::InvalidPlaneNormal { .. }), "{err}");
    }
    let err = PlaneCollider::new(Vec3::new(f64::NAN, 0.0, 0.0), Vec3::y(), 0.5).unwrap_err();
    assert!(
        matches!(
            err,
            SimError::InvalidParameter {
                parameter: "point",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn restitution_outside_zero_one_is_refused() {
    for r in [-0.1, 1.0 + 1e-12, 2.0, f64::NAN, f64::INFINITY] {
        let err = PlaneCollider::floor(0.0, r).unwrap_err();
        assert!(
            matches!(err, SimError::InvalidParameter { parameter: "restitution", value, .. } if value.to_bits() == r.to_bits()),
            "{err}"
        );
        let plane = PlaneCollider::floor(0.0, 0.5).unwrap();
        assert!(plane.with_restitution(r).is_err());
    }
    for r in [0.0, 1.0] {
        assert!(PlaneCollider::floor(0.0, r).is_ok());
    }
}

#[test]
fn negative_or_non_finite_friction_is_refused() {
    let floor = PlaneCollider::floor(0.0, 0.5).unwrap();
    let cases = [
        (Friction::Linear { k_f: -1.0 }, "k_f"),
        (Friction::Linear { k_f: f64::NAN }, "k_f"),
        (
            Friction::Coulomb {
                mu_s: -0.5,
                mu_k: 0.0,
            },
            "mu_s",
        ),
        (
            Friction::Coulomb {
                mu_s: 0.5,
                mu_k: -0.1,
            },
            "mu_k",
        ),
        (
            Friction::Coulomb {
                mu_s: 0.3,
                mu_k: 0.5,
            },
            "mu_k",
        ),
    ];
    for (friction, name) in cases {
        let err = floor.with_friction(friction).unwrap_err();
        assert!(
            matches!(err, SimError::InvalidParameter { parameter, .. } if parameter == name),
            "{friction:?}: {err}"
        );
    }
}

#[test]
fn bad_contact_settings_and_plane_indices_are_refused() {
    let mut sys = ParticleSystem::new();
    let bad = ContactSettings {
        tolerance: -1.0,
        ..ContactSettings::default()
    };
    assert!(matches!(
        sys.set_contact_settings(bad),
        Err(SimError::InvalidParameter {
            parameter: "tolerance",
            ..
        })
    ));
    let floor = PlaneCollider::floor(0.0, 0.5).unwrap();
    assert!(matches!(
        sys.set_plane(0, floor),
        Err(SimError::PlaneOutOfRange { index: 0, len: 0 })
    ));
    assert_eq!(sys.add_plane(floor), 0);
    assert!(sys.set_plane(0, floor).is_ok());
}
