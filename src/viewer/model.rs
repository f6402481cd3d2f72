//! The editing model: the scene file's [`Scene`] (the format of
//! `phasespace run`), with the edits the viewer's tools make on it.
//!
//! The viewer never edits a [`ParticleSystem`] in place. Every edit changes
//! the scene, and the running system is rebuilt from it ([`Model::build`],
//! the scene module's own build, so a scene runs in the viewer exactly as
//! in `phasespace run`); the live positions and velocities of the
//! particles that survive the edit are carried over by
//! [`Runner::rebuild`](super::runner::Runner::rebuild), so editing while the
//! simulation runs does not snap the scene back to its start.
//!
//! A scene is an ordered list of elements; a particle's index is its rank
//! among the `Particle` elements. The model keeps a derived view (the
//! particles with how they move, the springs, the planes, the edges of
//! energy constraints), refreshed after every edit, for drawing and
//! picking. Elements the viewer has no tool for (energy constraints, other
//! friction models, tolerances) are kept as they are and saved back.

use super::error::ViewerError;
use crate::scene::{self, CollisionPolicy, Element, FrictionModel, IntegratorSettings, Scene};
use crate::sim::{ParticleSystem, Vec3};
use std::path::Path;

/// How a particle moves: free (integrated) or controlled (reference §5).
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Control {
    /// Integrated by the solver.
    Free,
    /// An anchor.
    Fixed,
    /// A motor driving the particle around a circle.
    Circle {
        /// Centre `c` (m).
        center: Vec3,
        /// Radius `R` (m).
        radius: f64,
    },
}

/// A particle as the viewer shows it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Particle {
    /// Mass (kg).
    pub mass: f64,
    /// Initial position (m).
    pub x: Vec3,
    /// Free or controlled.
    pub control: Control,
}

/// A damped spring of eq. 1 as the viewer shows it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Spring {
    /// First particle.
    pub a: usize,
    /// Second particle.
    pub b: usize,
    /// Rest length (m).
    pub rest: f64,
    /// Stiffness (N/m).
    pub ks: f64,
    /// Damping (N·s/m).
    pub kd: f64,
}

/// A plane collider as the viewer shows it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// A point on the plane (m).
    pub point: Vec3,
    /// The inward normal (any non-zero length).
    pub normal: Vec3,
    /// Coefficient of restitution, `0 ≤ r ≤ 1`.
    pub restitution: f64,
    /// Linear friction coefficient `k_f ≥ 0` (0: frictionless).
    pub friction: f64,
}

/// The derived view of the scene.
#[derive(Clone, Debug, Default, PartialEq)]
struct View {
    particles: Vec<Particle>,
    /// Springs and the index of their element.
    springs: Vec<(Spring, usize)>,
    /// Planes and the index of their element.
    planes: Vec<(Plane, usize)>,
    /// Lines between particles of energy constraints.
    constraint_edges: Vec<(usize, usize)>,
}

/// The scene being edited.
#[derive(Clone, Debug, PartialEq)]
pub struct Model {
    scene: Scene,
    view: View,
}

impl Default for Model {
    fn default() -> Self {
        Self::new()
    }
}

fn v3(a: &[f64; 3]) -> Vec3 {
    Vec3::new(a[0], a[1], a[2])
}

fn arr(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

impl Model {
    /// An empty scene: earth gravity, a little drag, symplectic Euler at
    /// `dt = 1 ms`.
    pub fn new() -> Self {
        Self::from_scene(Scene {
            name: "viewer".into(),
            description: String::new(),
            duration: 10.0,
            integrator: IntegratorSettings {
                name: "symplectic-euler".into(),
                dt: 1e-3,
                rtol: None,
                atol: None,
                collisions: CollisionPolicy::Displace,
            },
            elements: vec![
                Element::Gravity {
                    g: [0.0, -9.81, 0.0],
                },
                Element::Drag { k: 0.01 },
            ],
        })
    }

    /// The model of a scene.
    pub fn from_scene(scene: Scene) -> Self {
        let mut m = Self {
            scene,
            view: View::default(),
        };
        m.refresh();
        m
    }

    /// The scene as it would be saved.
    pub fn scene(&self) -> &Scene {
        &self.scene
    }

    /// The `cloth-N` benchmark scene (shared/scenes §1), with its own
    /// constants, step and integrator.
    pub fn cloth(n: usize) -> Result<Self, ViewerError> {
        let cloth = crate::sim::scenes::cloth::Cloth::new(n)?;
        let h = cloth.spacing();
        let mut elements = Vec::new();
        for i in 0..n {
            for j in 0..n {
                elements.push(Element::Particle {
                    mass: cloth.mass(),
                    x: [j as f64 * h, -(i as f64) * h, 0.0],
                    v: [0.0; 3],
                });
            }
        }
        for p in [0, n - 1] {
            elements.push(Element::Fixed {
                particle: p,
                at: None,
            });
        }
        for s in cloth.springs(1.0) {
            elements.push(Element::Spring {
                a: s.particles[0],
                b: s.particles[1],
                ks: s.ks,
                kd: s.kd,
                rest: Some(s.rest),
            });
        }
        elements.push(Element::Gravity {
            g: [0.0, -9.81, 0.0],
        });
        elements.push(Element::Drag { k: cloth.mass() });
        Ok(Self::from_scene(Scene {
            name: format!("cloth-{n}"),
            description: "the cloth-N benchmark scene".into(),
            duration: 1.0,
            integrator: IntegratorSettings {
                name: "symplectic-euler".into(),
                dt: crate::sim::scenes::cloth::DT,
                rtol: None,
                atol: None,
                collisions: CollisionPolicy::Displace,
            },
            elements,
        }))
    }

    fn refresh(&mut self) {
        let mut v = View::default();
        for e in &self.scene.elements {
            if let Element::Particle { mass, x, .. } = e {
                v.particles.push(Particle {
                    mass: *mass,
                    x: v3(x),
                    control: Control::Free,
                });
            }
        }
        let n = v.particles.len();
        for (k, e) in self.scene.elements.iter().enumerate() {
            match e {
                Element::Fixed { particle, .. } if *particle < n => {
                    v.particles[*particle].control = Control::Fixed;
                }
                Element::Motor {
                    particle,
                    center,
                    radius,
                    ..
                } if *particle < n => {
                    v.particles[*particle].control = Control::Circle {
                        center: v3(center),
                        radius: *radius,
                    };
                }
                Element::Spring { a, b, ks, kd, rest } if *a < n && *b < n => {
                    let rest =
                        rest.unwrap_or_else(|| (v.particles[*a].x - v.particles[*b].x).norm());
                    let s = Spring {
                        a: *a,
                        b: *b,
                        rest,
                        ks: *ks,
                        kd: *kd,
                    };
                    v.springs.push((s, k));
                }
                Element::Constraint { .. } => {
                    v.constraint_edges
                        .extend(e.edges().into_iter().filter(|(a, b)| *a < n && *b < n));
                }
                Element::Plane {
                    point,
                    normal,
                    restitution,
                    friction,
                } => {
                    let friction = match friction {
                        FrictionModel::Linear { k_f } => *k_f,
                        _ => 0.0,
                    };
                    let p = Plane {
                        point: v3(point),
                        normal: v3(normal),
                        restitution: *restitution,
                        friction,
                    };
                    v.planes.push((p, k));
                }
                _ => {}
            }
        }
        self.view = v;
    }

    // ----- reading -------------------------------------------------------

    /// The particles.
    pub fn particles(&self) -> &[Particle] {
        &self.view.particles
    }

    /// The springs.
    pub fn springs(&self) -> impl ExactSizeIterator<Item = &Spring> + '_ {
        self.view.springs.iter().map(|(s, _)| s)
    }

    /// Number of springs.
    pub fn spring_count(&self) -> usize {
        self.view.springs.len()
    }

    /// The plane colliders.
    pub fn planes(&self) -> impl ExactSizeIterator<Item = &Plane> + '_ {
        self.view.planes.iter().map(|(p, _)| p)
    }

    /// Lines between consecutive particles of energy constraints.
    pub fn constraint_edges(&self) -> &[(usize, usize)] {
        &self.view.constraint_edges
    }

    /// Gravitational acceleration (m/s²): the sum of the gravity elements.
    pub fn gravity(&self) -> Vec3 {
        self.scene
            .elements
            .iter()
            .filter_map(|e| match e {
                Element::Gravity { g } => Some(v3(g)),
                _ => None,
            })
            .sum()
    }

    /// Global drag coefficient (N·s/m): the sum of the drag elements.
    pub fn drag(&self) -> f64 {
        self.scene
            .elements
            .iter()
            .filter_map(|e| match e {
                Element::Drag { k } => Some(*k),
                _ => None,
            })
            .sum()
    }

    /// The integrator settings (name, step, tolerances, collision policy).
    pub fn integrator(&self) -> &IntegratorSettings {
        &self.scene.integrator
    }

    /// Whether the scene leaves the x–y plane: the viewer then starts in 3D.
    pub fn is_3d(&self) -> bool {
        self.scene.elements.iter().any(|e| match e {
            Element::Particle { x, v, .. } => x[2] != 0.0 || v[2] != 0.0,
            Element::Plane { normal, .. } => normal[2] != 0.0,
            Element::Gravity { g } => g[2] != 0.0,
            _ => false,
        })
    }

    // ----- editing ---------------------------------------------------------

    /// Add a free particle of mass `mass` at rest at `x`; returns its index.
    pub fn add_particle(&mut self, mass: f64, x: Vec3) -> usize {
        let index = self.view.particles.len();
        self.scene.elements.push(Element::Particle {
            mass,
            x: arr(&x),
            v: [0.0; 3],
        });
        self.refresh();
        index
    }

    /// Add a spring.
    pub fn add_spring(&mut self, s: Spring) {
        self.scene.elements.push(Element::Spring {
            a: s.a,
            b: s.b,
            ks: s.ks,
            kd: s.kd,
            rest: Some(s.rest),
        });
        self.refresh();
    }

    /// Add a plane (linear friction when `friction > 0`).
    pub fn add_plane(&mut self, p: Plane) {
        let friction = if p.friction > 0.0 {
            FrictionModel::Linear { k_f: p.friction }
        } else {
            FrictionModel::None
        };
        self.scene.elements.push(Element::Plane {
            point: arr(&p.point),
            normal: arr(&p.normal),
            restitution: p.restitution,
            friction,
        });
        self.refresh();
    }

    fn clear_control(&mut self, i: usize) {
        self.scene.elements.retain(|e| {
            !matches!(e, Element::Fixed { particle, .. } | Element::Motor { particle, .. } if *particle == i)
        });
    }

    /// Free particle `i` from any controller.
    pub fn set_free(&mut self, i: usize) {
        self.clear_control(i);
        self.refresh();
    }

    /// Fix particle `i` at `at` (its current position in the running system).
    pub fn set_fixed(&mut self, i: usize, at: Vec3) {
        self.clear_control(i);
        self.scene.elements.push(Element::Fixed {
            particle: i,
            at: Some(arr(&at)),
        });
        self.refresh();
    }

    /// Make particle `i` a motor on the circle of `radius` around `center`
    /// in the x–y plane, `θ = phase + omega t`.
    pub fn set_motor(&mut self, i: usize, center: Vec3, radius: f64, omega: f64, phase: f64) {
        self.clear_control(i);
        self.scene.elements.push(Element::Motor {
            particle: i,
            center: arr(&center),
            radius,
            omega,
            phase,
            normal: [0.0, 0.0, 1.0],
        });
        self.refresh();
    }

    /// Set every spring's `ks` and `kd`.
    pub fn set_spring_constants(&mut self, ks: f64, kd: f64) {
        for e in &mut self.scene.elements {
            if let Element::Spring { ks: k, kd: d, .. } = e {
                *k = ks;
                *d = kd;
            }
        }
        self.refresh();
    }

    /// Set gravity (m/s²) and global drag (N·s/m); zero removes the element.
    pub fn set_forces(&mut self, gravity: Vec3, drag: f64) {
        self.scene
            .elements
            .retain(|e| !matches!(e, Element::Gravity { .. } | Element::Drag { .. }));
        if gravity != Vec3::zeros() {
            self.scene
                .elements
                .push(Element::Gravity { g: arr(&gravity) });
        }
        if drag != 0.0 {
            self.scene.elements.push(Element::Drag { k: drag });
        }
        self.refresh();
    }

    /// Set the integrator settings.
    pub fn set_integrator(&mut self, settings: IntegratorSettings) {
        self.scene.integrator = settings;
    }

    /// Remove particle `i` and everything on it (springs, constraints,
    /// controllers); the particles after it move down one index, in every
    /// element that names particles (a `Pair`'s `on` list too). A `Pair`
    /// restricted to `on` loses `i` from its list, and goes when its list
    /// empties (an empty list would mean "all particles"). Returns, for
    /// each remaining particle, its index before the removal.
    pub fn remove_particle(&mut self, i: usize) -> Vec<usize> {
        let n = self.view.particles.len();
        if i >= n {
            return (0..n).collect();
        }
        let mut rank = 0;
        self.scene.elements.retain(|e| match e {
            Element::Particle { .. } => {
                rank += 1;
                rank - 1 != i
            }
            Element::Fixed { particle, .. } | Element::Motor { particle, .. } => *particle != i,
            Element::Spring { a, b, .. } => *a != i && *b != i,
            Element::Constraint { particles, .. } => !particles.contains(&i),
            Element::Pair { on, .. } if !on.is_empty() => on.iter().any(|&k| k != i),
            _ => true,
        });
        let shift = |k: &mut usize| {
            if *k > i {
                *k -= 1;
            }
        };
        for e in &mut self.scene.elements {
            match e {
                Element::Fixed { particle, .. } | Element::Motor { particle, .. } => {
                    shift(particle)
                }
                Element::Spring { a, b, .. } => {
                    shift(a);
                    shift(b);
                }
                Element::Constraint { particles, .. } => particles.iter_mut().for_each(shift),
                Element::Pair { on, .. } => {
                    on.retain(|&k| k != i);
                    on.iter_mut().for_each(shift);
                }
                _ => {}
            }
        }
        self.refresh();
        (0..n - 1).map(|k| if k >= i { k + 1 } else { k }).collect()
    }

    /// Remove spring `k` (no-op when out of range).
    pub fn remove_spring(&mut self, k: usize) {
        if let Some(&(_, e)) = self.view.springs.get(k) {
            self.scene.elements.remove(e);
            self.refresh();
        }
    }

    /// Remove plane `k` (no-op when out of range).
    pub fn remove_plane(&mut self, k: usize) {
        if let Some(&(_, e)) = self.view.planes.get(k) {
            self.scene.elements.remove(e);
            self.refresh();
        }
    }

    // ----- building and files ------------------------------------------------

    /// The particle system of this scene at `t = 0` (the scene module's
    /// build; a bad value is its error, naming the element).
    pub fn build(&self) -> Result<ParticleSystem, ViewerError> {
        self.scene.build().map_err(|e| ViewerError::Scene {
            message: e.to_string(),
        })
    }

    /// Load a scene file (the format of `phasespace run`).
    pub fn load(path: &Path) -> Result<Self, ViewerError> {
        let loaded = scene::load(path).map_err(|e| ViewerError::Scene {
            message: e.to_string(),
        })?;
        Ok(Self::from_scene(loaded.scene))
    }

    /// Save the scene to a file (the format of `phasespace run`).
    pub fn save(&self, path: &Path) -> Result<(), ViewerError> {
        scene::save(&self.scene, path).map_err(|e| ViewerError::File {
            path: path.to_path_buf(),
            message: e.to_string(),
        })
    }
}
