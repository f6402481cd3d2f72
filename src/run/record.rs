//! What a run keeps of its samples: each sample is streamed to
//! `trajectory.csv` (`t,particle,x,y,z,vx,vy,vz`, one row per particle)
//! and `energy.csv` (`t,kinetic,gravitational,elastic,total`) as it is
//! taken, and only evenly spaced subsets stay in memory for the pictures.
//!
//! With `S` samples expected, every `⌈S / PLOT_POINTS⌉`-th energy and every
//! `⌈S / F⌉`-th set of positions is kept, `F = min(120, max(2,
//! FRAME_POSITIONS / n))` for `n` particles; the last sample is always
//! kept. Memory is therefore bounded by about `PLOT_POINTS` energies and
//! `max(3n, FRAME_POSITIONS + n)` positions, whatever the run's length.
//!
//! The drift `E(t) − E(0)` is accumulated over every sample whose energy
//! is finite; the first sample whose energy is not (a kinetic energy that
//! overflows, say) is remembered, so no NaN or infinity is folded into a
//! number the summary prints as if it were one.

use super::atomic::AtomicFile;
use super::RunError;
use phasespace_sim::{Energy, ParticleSystem, Vec3};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Most energy samples kept for the plot.
pub const PLOT_POINTS: u64 = 2000;

/// Most positions kept for the animation, over all its frames.
pub const FRAME_POSITIONS: u64 = 4_000_000;

/// Most frames of the animation.
const MAX_FRAMES: u64 = 120;

/// The energy at one sample time.
#[derive(Clone, Copy, Debug)]
pub struct EnergySample {
    /// Time (s).
    pub t: f64,
    /// Energy by account (J).
    pub energy: Energy,
}

/// The positions at one sample time.
#[derive(Clone, Debug)]
pub struct Frame {
    /// Time (s).
    pub t: f64,
    /// Positions (m).
    pub x: Vec<Vec3>,
}

/// The drift of the total energy over a run's samples.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Drift {
    /// `max |E(t) − E(0)|` over the samples with a finite energy (J).
    pub max_abs: f64,
    /// The first sample time at which the energy was not finite (s).
    pub not_finite_at: Option<f64>,
    /// Samples whose energy was finite.
    pub finite_samples: u64,
}

/// The streaming side of a run (see the module docs).
pub(super) struct Recorder {
    trajectory: Option<AtomicFile>,
    energy_csv: Option<AtomicFile>,
    plot_stride: u64,
    frame_stride: u64,
    count: u64,
    last_t: Option<f64>,
    e0: f64,
    drift: Drift,
    last_energy: Energy,
    energy: Vec<EnergySample>,
    frames: Vec<Frame>,
}

/// What a finished recorder hands back.
pub(super) struct Recorded {
    pub samples: u64,
    pub drift: Drift,
    pub last_energy: Energy,
    pub energy: Vec<EnergySample>,
    pub frames: Vec<Frame>,
    pub files: Vec<PathBuf>,
}

fn io(file: &AtomicFile) -> impl Fn(std::io::Error) -> RunError + '_ {
    move |e| RunError::Io(format!("{}: {e}", file.path().display()))
}

impl Recorder {
    /// Stream into `dir` (if given), expecting about `expected` samples of
    /// `n` particles.
    pub fn new(dir: Option<&Path>, e0: f64, expected: u64, n: usize) -> Result<Self, RunError> {
        let (trajectory, energy_csv) = match dir {
            Some(dir) => {
                std::fs::create_dir_all(dir)
                    .map_err(|e| RunError::Io(format!("{}: {e}", dir.display())))?;
                let mut t =
                    AtomicFile::create(&dir.join("trajectory.csv")).map_err(RunError::Io)?;
                writeln!(t, "t,particle,x,y,z,vx,vy,vz").map_err(io(&t))?;
                let mut e = AtomicFile::create(&dir.join("energy.csv")).map_err(RunError::Io)?;
                writeln!(e, "t,kinetic,gravitational,elastic,total").map_err(io(&e))?;
                (Some(t), Some(e))
            }
            None => (None, None),
        };
        let frames = (FRAME_POSITIONS / (n as u64).max(1)).clamp(2, MAX_FRAMES);
        Ok(Self {
            trajectory,
            energy_csv,
            plot_stride: expected.div_ceil(PLOT_POINTS).max(1),
            frame_stride: expected.div_ceil(frames).max(1),
            count: 0,
            last_t: None,
            e0,
            drift: Drift::default(),
            last_energy: Energy::default(),
            energy: Vec::new(),
            frames: Vec::new(),
        })
    }

    /// Record the current state of `sys`; `last` keeps it in the plot and
    /// the animation whatever the strides. A second sample at the same
    /// time is not recorded.
    pub fn record(&mut self, sys: &ParticleSystem, last: bool) -> Result<(), RunError> {
        let t = sys.time();
        if self.last_t == Some(t) {
            return Ok(());
        }
        self.last_t = Some(t);
        let energy = sys.energy();
        let total = energy.total();
        if total.is_finite() && self.e0.is_finite() {
            self.drift.max_abs = self.drift.max_abs.max((total - self.e0).abs());
            self.drift.finite_samples += 1;
        } else if self.drift.not_finite_at.is_none() {
            self.drift.not_finite_at = Some(t);
        }
        self.last_energy = energy;
        if let Some(f) = &mut self.energy_csv {
            writeln!(
                f,
                "{t},{},{},{},{total}",
                energy.kinetic, energy.gravitational, energy.elastic
            )
            .map_err(io(f))?;
        }
        if let Some(f) = &mut self.trajectory {
            for (i, (x, v)) in sys.positions().iter().zip(sys.velocities()).enumerate() {
                writeln!(f, "{t},{i},{},{},{},{},{},{}", x.x, x.y, x.z, v.x, v.y, v.z)
                    .map_err(io(f))?;
            }
        }
        if last || self.count.is_multiple_of(self.plot_stride) {
            self.energy.push(EnergySample { t, energy });
        }
        if last || self.count.is_multiple_of(self.frame_stride) {
            self.frames.push(Frame {
                t,
                x: sys.positions().to_vec(),
            });
        }
        self.count += 1;
        Ok(())
    }

    /// Close the streamed files (renamed into place).
    pub fn finish(self) -> Result<Recorded, RunError> {
        let mut files = Vec::new();
        for f in [self.trajectory, self.energy_csv].into_iter().flatten() {
            let path = f.path().to_path_buf();
            f.commit().map_err(RunError::Io)?;
            files.push(path);
        }
        Ok(Recorded {
            samples: self.count,
            drift: self.drift,
            last_energy: self.last_energy,
            energy: self.energy,
            frames: self.frames,
            files,
        })
    }
}
