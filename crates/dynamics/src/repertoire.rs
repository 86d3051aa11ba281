//! The gait repertoire (Sec. V-B): the elites of MAP-Elites over the final
//! (x, y) displacement, one gait per cell of a grid, with each gait's baseline
//! outcomes in the default environment.

use crate::arc::ArcParams;
use crate::artifact::{self, Artifact, ArtifactError, ArtifactKind};
use crate::baseline::Baseline;
use serde::{Deserialize, Serialize};
use std::path::Path;
use thiserror::Error;

/// Genes of one gait: 8 motors x (amplitude, phase, duty cycle), each in
/// [0, 1] (Sec. V-A).
///
/// The one definition in the workspace: the robot's controller, which owns
/// the genome layout (`robot::controller`), re-exports it and asserts at
/// compile time that its layout (6 genes per leg x 4 legs) fills it.
pub const GENE_COUNT: usize = 24;
/// Cells per axis of the MAP-Elites grid (Sec. V-B: 32 x 32).
pub const GRID_CELLS_PER_AXIS: u16 = 32;
/// Half-width of the MAP-Elites grid, metres (Sec. V-B: [-4.8, 4.8]^2, so
/// cells of 0.3 m).
pub const GRID_HALF_EXTENT: f64 = 4.8;

/// Most cells a grid may have (1024 x 1024): bounds the cell index a bad file
/// could make us allocate.
pub const MAX_GRID_CELLS: usize = 1 << 20;

/// A regular grid over the (dx, dy) behaviour space. Cell `[i, j]` covers
/// x in [min_x + i size_x, min_x + (i + 1) size_x) and likewise for y; the
/// upper edge belongs to the last cell.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grid {
    /// Number of cells along x and y.
    pub cells: [u16; 2],
    /// Lower corner (x, y), metres.
    pub min: [f64; 2],
    /// Upper corner (x, y), metres.
    pub max: [f64; 2],
}

impl Default for Grid {
    /// The paper's grid: 32 x 32 on [-4.8, 4.8]^2.
    fn default() -> Self {
        Self {
            cells: [GRID_CELLS_PER_AXIS; 2],
            min: [-GRID_HALF_EXTENT; 2],
            max: [GRID_HALF_EXTENT; 2],
        }
    }
}

impl Grid {
    /// Checks the grid is usable: at least one cell per axis, at most
    /// [`MAX_GRID_CELLS`] in all, finite corners with min < max.
    pub fn validate(&self) -> Result<(), RepertoireError> {
        if self.cell_count() > MAX_GRID_CELLS {
            return Err(RepertoireError::InvalidGrid(*self));
        }
        for axis in 0..2 {
            let (lo, hi) = (self.min[axis], self.max[axis]);
            if self.cells[axis] == 0 || !lo.is_finite() || !hi.is_finite() || lo >= hi {
                return Err(RepertoireError::InvalidGrid(*self));
            }
        }
        Ok(())
    }

    /// Total number of cells.
    pub fn cell_count(&self) -> usize {
        usize::from(self.cells[0]) * usize::from(self.cells[1])
    }

    /// Width of a cell along x and y, metres.
    pub fn cell_size(&self) -> [f64; 2] {
        [0, 1].map(|a| (self.max[a] - self.min[a]) / f64::from(self.cells[a]))
    }

    /// Whether `cell` lies in the grid.
    pub fn contains(&self, cell: [u16; 2]) -> bool {
        cell[0] < self.cells[0] && cell[1] < self.cells[1]
    }

    /// The cell holding displacement `(dx, dy)`; `None` outside the grid or for
    /// non-finite input.
    pub fn cell_of(&self, displacement: [f64; 2]) -> Option<[u16; 2]> {
        self.validate().ok()?;
        let size = self.cell_size();
        let mut cell = [0u16; 2];
        for axis in 0..2 {
            let d = displacement[axis];
            if !(d >= self.min[axis] && d <= self.max[axis]) {
                return None;
            }
            let index = ((d - self.min[axis]) / size[axis]).floor();
            let last = f64::from(self.cells[axis] - 1);
            // In range by the check above; the cast cannot truncate.
            cell[axis] = index.clamp(0.0, last) as u16;
        }
        Some(cell)
    }

    /// The centre of `cell`, metres (outside the grid for a cell outside it).
    pub fn cell_centre(&self, cell: [u16; 2]) -> [f64; 2] {
        let size = self.cell_size();
        [0, 1].map(|a| self.min[a] + (f64::from(cell[a]) + 0.5) * size[a])
    }

    /// Row-major index of `cell` (x fastest), `None` outside the grid.
    pub fn linear_index(&self, cell: [u16; 2]) -> Option<usize> {
        self.contains(cell)
            .then(|| usize::from(cell[1]) * usize::from(self.cells[0]) + usize::from(cell[0]))
    }
}

/// One elementary policy of the repertoire with its baseline outcomes in the
/// default environment (friction 1, full torque, no damage; Sec. V-B).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Gait {
    /// Controller genes, each in [0, 1] (Sec. V-A).
    pub genes: [f64; GENE_COUNT],
    /// Its MAP-Elites cell.
    pub cell: [u16; 2],
    /// MAP-Elites fitness: lifespan reward minus electrical cost.
    pub fitness: f64,
    /// Final displacement (dx, dy) in the start frame after one execution, m.
    pub displacement: [f64; 2],
    /// Change of yaw over the execution, radians in (-pi, pi].
    pub yaw_change: f64,
    /// Fitted arc of the execution (Sec. IV-C).
    pub arc: ArcParams,
    /// Loss of Eq. 33 of that fit, m^2.
    pub arc_fit_loss: f64,
    /// Steps before the torso touched the ground (the full execution if never).
    pub lifespan_steps: u32,
    /// Electrical cost of the execution.
    pub electrical_cost: f64,
    /// Its deployment baseline ([`Baseline`]): `None` until `sim-proc
    /// baseline` (or the end of a MAP-Elites run) has measured it. Every
    /// model reads the baseline, never the single noise-free draw above.
    pub baseline: Option<Baseline>,
}

impl Gait {
    /// The first non-finite numeric field or out-of-range gene, if any.
    fn check(&self) -> Result<(), String> {
        if let Some((i, g)) = self
            .genes
            .iter()
            .enumerate()
            .find(|(_, g)| !(0.0..=1.0).contains(*g))
        {
            return Err(format!("gene {i} is {g}, outside [0, 1]"));
        }
        let fields = [
            ("fitness", self.fitness),
            ("dx", self.displacement[0]),
            ("dy", self.displacement[1]),
            ("yaw_change", self.yaw_change),
            ("v", self.arc.v),
            ("omega", self.arc.omega),
            ("phi", self.arc.phi),
            ("arc_fit_loss", self.arc_fit_loss),
            ("electrical_cost", self.electrical_cost),
        ];
        if let Some((name, value)) = fields.iter().find(|(_, value)| !value.is_finite()) {
            return Err(format!("{name} is {value}"));
        }
        self.baseline.as_ref().map_or(Ok(()), Baseline::check)
    }

    /// Its deployment baseline, or the error that names the command that
    /// measures it.
    pub fn require_baseline(&self, index: usize) -> Result<&Baseline, RepertoireError> {
        self.baseline
            .as_ref()
            .ok_or(RepertoireError::MissingBaseline { index })
    }
}

/// Why a repertoire is not valid.
#[derive(Clone, Debug, PartialEq, Error)]
pub enum RepertoireError {
    /// The grid has no cells or bad corners.
    #[error("invalid grid {0:?}: need 1 to {MAX_GRID_CELLS} cells and finite min < max")]
    InvalidGrid(Grid),
    /// A gait's cell lies outside the grid.
    #[error("gait {index} has cell {cell:?}, outside the {cells:?} grid")]
    CellOutsideGrid {
        /// Index of the gait.
        index: usize,
        /// Its cell.
        cell: [u16; 2],
        /// The grid's cell counts.
        cells: [u16; 2],
    },
    /// Two gaits share a cell.
    #[error("gaits {first} and {second} both occupy cell {cell:?}")]
    DuplicateCell {
        /// The earlier gait.
        first: usize,
        /// The later gait.
        second: usize,
        /// The shared cell.
        cell: [u16; 2],
    },
    /// A gait has a non-finite value or a gene outside [0, 1].
    #[error("gait {index}: {reason}")]
    InvalidGait {
        /// Index of the gait.
        index: usize,
        /// What is wrong.
        reason: String,
    },
    /// A gait has no deployment baseline yet.
    #[error(
        "gait {index} has no deployment baseline; measure it with `colearn baseline --repertoire FILE --out FILE`"
    )]
    MissingBaseline {
        /// Index of the gait.
        index: usize,
    },
    /// More gaits than a u32 index can count.
    #[error("a repertoire holds at most u32::MAX gaits")]
    TooManyGaits,
}

/// What [`Repertoire::offer`] did with a gait.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Offer {
    /// The cell was empty; the gait was added at this index.
    Added(usize),
    /// The gait was fitter than the cell's elite and replaced it in place.
    Replaced {
        /// Index of the cell's gait (unchanged).
        index: usize,
        /// Fitness of the gait it replaced.
        previous_fitness: f64,
    },
    /// The cell's elite is at least as fit; nothing changed.
    Rejected,
}

/// On-disk form of a [`Repertoire`]: the grid and the gaits.
#[derive(Deserialize)]
struct RepertoireRecord {
    grid: Grid,
    gaits: Vec<Gait>,
}

/// The repertoire: a grid and its elites. A gait's position in `gaits` is its
/// identity (the index the planner commands); lookups by cell go through an
/// index rebuilt on construction and on load.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(from = "RepertoireRecord")]
pub struct Repertoire {
    grid: Grid,
    gaits: Vec<Gait>,
    /// For each grid cell (row-major), the index of its gait.
    #[serde(skip)]
    by_cell: Vec<Option<u32>>,
}

impl From<RepertoireRecord> for Repertoire {
    /// Builds the cell index without validating (see [`Repertoire::validate`]):
    /// cells outside the grid are not indexed and a repeated cell keeps its
    /// first gait.
    fn from(record: RepertoireRecord) -> Self {
        let mut repertoire = Self {
            grid: record.grid,
            gaits: record.gaits,
            by_cell: Vec::new(),
        };
        repertoire.rebuild_index();
        repertoire
    }
}

impl Repertoire {
    /// An empty repertoire over `grid`.
    pub fn empty(grid: Grid) -> Result<Self, RepertoireError> {
        Self::new(grid, Vec::new())
    }

    /// A repertoire of `gaits` over `grid`, checked by [`Self::validate`].
    pub fn new(grid: Grid, gaits: Vec<Gait>) -> Result<Self, RepertoireError> {
        let repertoire = Self::from(RepertoireRecord { grid, gaits });
        repertoire.validate()?;
        Ok(repertoire)
    }

    fn rebuild_index(&mut self) {
        let cells = if self.grid.validate().is_ok() {
            self.grid.cell_count()
        } else {
            0
        };
        self.by_cell = vec![None; cells];
        for (index, gait) in self.gaits.iter().enumerate() {
            if let (Some(slot), Ok(index)) =
                (self.grid.linear_index(gait.cell), u32::try_from(index))
                && let Some(entry) = self.by_cell.get_mut(slot)
            {
                entry.get_or_insert(index);
            }
        }
    }

    /// Checks the invariants: a valid grid, every cell inside it and used
    /// once, finite values, genes in [0, 1].
    pub fn validate(&self) -> Result<(), RepertoireError> {
        self.grid.validate()?;
        if u32::try_from(self.gaits.len()).is_err() {
            return Err(RepertoireError::TooManyGaits);
        }
        let mut seen: Vec<Option<usize>> = vec![None; self.grid.cell_count()];
        for (index, gait) in self.gaits.iter().enumerate() {
            let Some(slot) = self.grid.linear_index(gait.cell) else {
                return Err(RepertoireError::CellOutsideGrid {
                    index,
                    cell: gait.cell,
                    cells: self.grid.cells,
                });
            };
            if let Some(first) = seen[slot] {
                return Err(RepertoireError::DuplicateCell {
                    first,
                    second: index,
                    cell: gait.cell,
                });
            }
            seen[slot] = Some(index);
            gait.check()
                .map_err(|reason| RepertoireError::InvalidGait { index, reason })?;
        }
        Ok(())
    }

    /// The grid.
    pub fn grid(&self) -> &Grid {
        &self.grid
    }

    /// All gaits, by index.
    pub fn gaits(&self) -> &[Gait] {
        &self.gaits
    }

    /// Number of gaits.
    pub fn len(&self) -> usize {
        self.gaits.len()
    }

    /// Whether there are no gaits.
    pub fn is_empty(&self) -> bool {
        self.gaits.is_empty()
    }

    /// The gait at `index`.
    pub fn gait(&self, index: usize) -> Option<&Gait> {
        self.gaits.get(index)
    }

    /// Index of the gait in `cell`.
    pub fn index_at(&self, cell: [u16; 2]) -> Option<usize> {
        let slot = self.grid.linear_index(cell)?;
        self.by_cell
            .get(slot)
            .copied()
            .flatten()
            .map(|i| i as usize)
    }

    /// The gait in `cell`.
    pub fn gait_at(&self, cell: [u16; 2]) -> Option<&Gait> {
        self.index_at(cell).map(|i| &self.gaits[i])
    }

    /// The gait in the cell holding displacement `(dx, dy)`.
    pub fn gait_near(&self, displacement: [f64; 2]) -> Option<&Gait> {
        self.gait_at(self.grid.cell_of(displacement)?)
    }

    /// Number of occupied cells (equal to [`Self::len`] for a valid repertoire).
    pub fn filled_cells(&self) -> usize {
        self.by_cell.iter().filter(|c| c.is_some()).count()
    }

    /// The MAP-Elites archive update: `gait` takes its cell if the cell is
    /// empty or holds a less fit gait (replaced in place, keeping the index).
    /// Errors (and leaves the repertoire unchanged) for an invalid gait.
    pub fn offer(&mut self, gait: Gait) -> Result<Offer, RepertoireError> {
        let index = self.gaits.len();
        let Some(slot) = self.grid.linear_index(gait.cell) else {
            return Err(RepertoireError::CellOutsideGrid {
                index,
                cell: gait.cell,
                cells: self.grid.cells,
            });
        };
        gait.check()
            .map_err(|reason| RepertoireError::InvalidGait { index, reason })?;
        let Some(entry) = self.by_cell.get(slot).copied() else {
            return Err(RepertoireError::InvalidGrid(self.grid));
        };
        match entry {
            Some(existing) => {
                let existing = existing as usize;
                if gait.fitness > self.gaits[existing].fitness {
                    let previous_fitness = self.gaits[existing].fitness;
                    self.gaits[existing] = gait;
                    Ok(Offer::Replaced {
                        index: existing,
                        previous_fitness,
                    })
                } else {
                    Ok(Offer::Rejected)
                }
            }
            None => {
                let stored = u32::try_from(index).map_err(|_| RepertoireError::TooManyGaits)?;
                self.gaits.push(gait);
                self.by_cell[slot] = Some(stored);
                Ok(Offer::Added(index))
            }
        }
    }
}

impl Artifact for Repertoire {
    const KIND: ArtifactKind = ArtifactKind::Repertoire;
    /// Version 2: grid, then gaits with the fields of [`Gait`] in order
    /// (version 1 had no `baseline`).
    const FORMAT_VERSION: u32 = 2;

    fn validate(&self) -> Result<(), String> {
        Repertoire::validate(self).map_err(|e| e.to_string())
    }
}

/// The command that turns an older or unmeasured repertoire into one every
/// model can use.
pub const UPGRADE_COMMAND: &str = "colearn baseline --repertoire FILE --out FILE";

impl Repertoire {
    /// Saves the repertoire as an artifact file (atomically).
    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), ArtifactError> {
        artifact::save(self, path)
    }

    /// Loads a repertoire artifact file, checking it fully, including that
    /// every gait has its deployment baseline: what the models, the planner
    /// and the offline pipeline need. A version-1 file (before baselines) or
    /// one without baselines is refused with the command that upgrades it.
    pub fn load(path: impl AsRef<Path>) -> Result<Self, ArtifactError> {
        let path = path.as_ref();
        let repertoire = Self::load_unmeasured(path)?;
        if let Some(index) = repertoire.gaits.iter().position(|g| g.baseline.is_none()) {
            return Err(ArtifactError::Invalid {
                file: path.to_path_buf(),
                kind: ArtifactKind::Repertoire,
                reason: RepertoireError::MissingBaseline { index }.to_string(),
            });
        }
        Ok(repertoire)
    }

    /// Loads a repertoire whose gaits may lack baselines, reading format 1
    /// too (its gaits then have none): what `colearn baseline` upgrades.
    pub fn load_unmeasured(path: impl AsRef<Path>) -> Result<Self, ArtifactError> {
        let path = path.as_ref();
        match artifact::load::<Self>(path) {
            Err(ArtifactError::UnsupportedVersion { found: 1, .. }) => {
                let legacy: RepertoireV1 = artifact::load(path)?;
                let repertoire = Self::from(legacy);
                repertoire.validate().map_err(|e| ArtifactError::Invalid {
                    file: path.to_path_buf(),
                    kind: ArtifactKind::Repertoire,
                    reason: e.to_string(),
                })?;
                Ok(repertoire)
            }
            other => other,
        }
    }

    /// Every gait's deployment baseline, in gait order, or the error naming
    /// the first gait without one (and the command that measures it).
    pub fn baselines(&self) -> Result<Vec<Baseline>, RepertoireError> {
        self.gaits
            .iter()
            .enumerate()
            .map(|(i, g)| g.require_baseline(i).copied())
            .collect()
    }

    /// Whether every gait has its deployment baseline.
    pub fn is_measured(&self) -> bool {
        self.gaits.iter().all(|g| g.baseline.is_some())
    }

    /// Sets gait `i`'s baseline for every `i` (the lengths must match).
    pub fn set_baselines(&mut self, baselines: Vec<Baseline>) -> Result<(), RepertoireError> {
        if baselines.len() != self.gaits.len() {
            return Err(RepertoireError::InvalidGait {
                index: baselines.len().min(self.gaits.len()),
                reason: format!(
                    "{} baselines for {} gaits",
                    baselines.len(),
                    self.gaits.len()
                ),
            });
        }
        for (gait, baseline) in self.gaits.iter_mut().zip(baselines) {
            gait.baseline = Some(baseline);
        }
        self.validate()
    }

    /// The repertoire of the gaits at `indices` (in that order), with the
    /// same grid: the filtered repertoire of the offline pipeline.
    pub fn subset(&self, indices: &[usize]) -> Result<Self, RepertoireError> {
        let gaits = indices
            .iter()
            .map(|&i| {
                self.gaits
                    .get(i)
                    .copied()
                    .ok_or(RepertoireError::InvalidGait {
                        index: i,
                        reason: format!("no such gait (the repertoire has {})", self.gaits.len()),
                    })
            })
            .collect::<Result<Vec<_>, _>>()?;
        Self::new(self.grid, gaits)
    }
}

/// Format 1 of the repertoire: gaits without baselines. Read only, to upgrade.
#[derive(Deserialize, Serialize)]
struct RepertoireV1 {
    grid: Grid,
    gaits: Vec<GaitV1>,
}

#[derive(Deserialize, Serialize)]
struct GaitV1 {
    genes: [f64; GENE_COUNT],
    cell: [u16; 2],
    fitness: f64,
    displacement: [f64; 2],
    yaw_change: f64,
    arc: ArcParams,
    arc_fit_loss: f64,
    lifespan_steps: u32,
    electrical_cost: f64,
}

impl Artifact for RepertoireV1 {
    const KIND: ArtifactKind = ArtifactKind::Repertoire;
    const FORMAT_VERSION: u32 = 1;
}

impl From<RepertoireV1> for Repertoire {
    fn from(v1: RepertoireV1) -> Self {
        let gaits = v1
            .gaits
            .into_iter()
            .map(|g| Gait {
                genes: g.genes,
                cell: g.cell,
                fitness: g.fitness,
                displacement: g.displacement,
                yaw_change: g.yaw_change,
                arc: g.arc,
                arc_fit_loss: g.arc_fit_loss,
                lifespan_steps: g.lifespan_steps,
                electrical_cost: g.electrical_cost,
                baseline: None,
            })
            .collect();
        Self::from(RepertoireRecord {
            grid: v1.grid,
            gaits,
        })
    }
}
