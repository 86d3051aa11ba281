//! A human-readable summary of a repertoire and its CSV export.

use crate::repertoire::{GENE_COUNT, Repertoire};
use std::f64::consts::FRAC_PI_4;
use std::fmt;
use std::fs::File;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// Gaits whose final displacement is shorter than this (metres, half a grid
/// cell of Sec. V-B) count as "in place" rather than going in a direction.
pub const IN_PLACE_DISTANCE: f64 = 0.15;

/// Inclusive range of a quantity over the gaits.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Range {
    /// Smallest value.
    pub min: f64,
    /// Largest value.
    pub max: f64,
}

impl Range {
    fn of(values: impl Iterator<Item = f64>) -> Option<Self> {
        values.fold(None, |range, v| {
            Some(match range {
                None => Self { min: v, max: v },
                Some(Self { min, max }) => Self {
                    min: min.min(v),
                    max: max.max(v),
                },
            })
        })
    }
}

impl fmt::Display for Range {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "[{:.3}, {:.3}]", self.min, self.max)
    }
}

/// Counts of gaits by the direction of their final displacement: the quarter
/// of the plane (90 deg sectors centred on the axes) it points into, or in
/// place when shorter than [`IN_PLACE_DISTANCE`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DirectionCoverage {
    /// Mostly +x.
    pub forwards: usize,
    /// Mostly -x.
    pub backwards: usize,
    /// Mostly +y.
    pub left: usize,
    /// Mostly -y.
    pub right: usize,
    /// Displacement shorter than [`IN_PLACE_DISTANCE`].
    pub in_place: usize,
}

/// What a repertoire holds, at a glance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RepertoireSummary {
    /// Number of gaits.
    pub gait_count: usize,
    /// Occupied cells.
    pub filled_cells: usize,
    /// Cells in the grid.
    pub total_cells: usize,
    /// Gaits by direction.
    pub directions: DirectionCoverage,
    /// Fitness range (`None` when empty).
    pub fitness: Option<Range>,
    /// Range of dx (`None` when empty).
    pub dx: Option<Range>,
    /// Range of dy (`None` when empty).
    pub dy: Option<Range>,
    /// Longest final displacement, metres (0 when empty).
    pub max_distance: f64,
}

impl RepertoireSummary {
    /// Summarises `repertoire`.
    pub fn of(repertoire: &Repertoire) -> Self {
        let gaits = repertoire.gaits();
        let mut directions = DirectionCoverage::default();
        for gait in gaits {
            let [dx, dy] = gait.displacement;
            if dx.hypot(dy) < IN_PLACE_DISTANCE {
                directions.in_place += 1;
                continue;
            }
            let angle = dy.atan2(dx);
            if angle.abs() <= FRAC_PI_4 {
                directions.forwards += 1;
            } else if angle.abs() >= 3.0 * FRAC_PI_4 {
                directions.backwards += 1;
            } else if angle > 0.0 {
                directions.left += 1;
            } else {
                directions.right += 1;
            }
        }
        Self {
            gait_count: gaits.len(),
            filled_cells: repertoire.filled_cells(),
            total_cells: repertoire.grid().cell_count(),
            directions,
            fitness: Range::of(gaits.iter().map(|g| g.fitness)),
            dx: Range::of(gaits.iter().map(|g| g.displacement[0])),
            dy: Range::of(gaits.iter().map(|g| g.displacement[1])),
            max_distance: gaits
                .iter()
                .map(|g| g.displacement[0].hypot(g.displacement[1]))
                .fold(0.0, f64::max),
        }
    }
}

impl fmt::Display for RepertoireSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let percent = if self.total_cells > 0 {
            100.0 * self.filled_cells as f64 / self.total_cells as f64
        } else {
            0.0
        };
        writeln!(
            f,
            "gaits: {} in {} of {} cells ({percent:.1}%)",
            self.gait_count, self.filled_cells, self.total_cells
        )?;
        let d = &self.directions;
        writeln!(
            f,
            "directions: forwards {}, backwards {}, left {}, right {}, in place {}",
            d.forwards, d.backwards, d.left, d.right, d.in_place
        )?;
        let show = |r: Option<Range>| r.map_or_else(|| "-".to_string(), |r| r.to_string());
        writeln!(f, "fitness: {}", show(self.fitness))?;
        write!(
            f,
            "displacement: dx {}, dy {}, longest {:.3} m",
            show(self.dx),
            show(self.dy),
            self.max_distance
        )
    }
}

impl Repertoire {
    /// [`RepertoireSummary::of`] this repertoire.
    pub fn summary(&self) -> RepertoireSummary {
        RepertoireSummary::of(self)
    }

    /// Writes one CSV row per gait after a header: index, cell_x, cell_y,
    /// fitness, dx, dy, yaw, v, omega, phi (the MAP-Elites evaluation), then
    /// gene_0 .. gene_23, then the deployment baseline's dx, dy, v, omega,
    /// phi and the spread of dx and dy (empty without a baseline). Angles in
    /// radians; numbers in Rust's shortest round-trip form.
    pub fn write_csv<W: Write>(&self, mut out: W) -> io::Result<()> {
        write!(out, "index,cell_x,cell_y,fitness,dx,dy,yaw,v,omega,phi")?;
        for i in 0..GENE_COUNT {
            write!(out, ",gene_{i}")?;
        }
        writeln!(
            out,
            ",baseline_dx,baseline_dy,baseline_v,baseline_omega,baseline_phi,spread_dx,spread_dy"
        )?;
        for (index, g) in self.gaits().iter().enumerate() {
            write!(
                out,
                "{index},{},{},{},{},{},{},{},{},{}",
                g.cell[0],
                g.cell[1],
                g.fitness,
                g.displacement[0],
                g.displacement[1],
                g.yaw_change,
                g.arc.v,
                g.arc.omega,
                g.arc.phi
            )?;
            for gene in g.genes {
                write!(out, ",{gene}")?;
            }
            match &g.baseline {
                Some(b) => writeln!(
                    out,
                    ",{},{},{},{},{},{},{}",
                    b.displacement[0],
                    b.displacement[1],
                    b.arc.v,
                    b.arc.omega,
                    b.arc.phi,
                    b.spread[0],
                    b.spread[1]
                )?,
                None => writeln!(out, ",,,,,,,")?,
            }
        }
        out.flush()
    }

    /// [`Self::write_csv`] into the file at `path` (created or truncated).
    pub fn save_csv(&self, path: impl AsRef<Path>) -> io::Result<()> {
        let path = path.as_ref();
        let file = File::create(path).map_err(|e| {
            io::Error::new(e.kind(), format!("cannot create {}: {e}", path.display()))
        })?;
        self.write_csv(BufWriter::new(file))
            .map_err(|e| io::Error::new(e.kind(), format!("cannot write {}: {e}", path.display())))
    }
}
