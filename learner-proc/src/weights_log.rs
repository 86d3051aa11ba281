//! The mixture weights behind every published table, as a CSV file a
//! recording or a notebook reads after the run (`colearn run --record`).
//!
//! The mixture-weights service is for live readers, which may miss samples
//! (its queue overflows safely); this log is the complete record. One line
//! per published table, written as the table goes out:
//! `episode,step,system_version,w0,w1,...` (the clusters' weights, then the
//! new situation's, Eq. 53). A learner that is restarted appends to the same
//! file and may publish a step's table again: readers keep the last line of
//! each step. A line cut short by a kill (no newline) is dropped.

use std::collections::BTreeMap;
use std::fs::{File, OpenOptions};
use std::io::{self, BufRead, BufReader, Write};
use std::path::Path;

/// The weights behind one step's table.
#[derive(Clone, Debug, PartialEq)]
pub struct StepWeights {
    /// The episode (numbered from 0, as in message headers).
    pub episode: u64,
    /// The step the table is for.
    pub step: u32,
    /// The adaptation system's version behind the table.
    pub system_version: u64,
    /// The clusters' weights, then the new situation's.
    pub weights: Vec<f64>,
}

/// Appends [`StepWeights`] lines to a file.
#[derive(Debug)]
pub struct WeightsLog {
    file: File,
    line: String,
}

impl WeightsLog {
    /// Opens `path` for appending (created if missing).
    pub fn append(path: &Path) -> io::Result<Self> {
        let file = OpenOptions::new().create(true).append(true).open(path)?;
        Ok(Self {
            file,
            line: String::new(),
        })
    }

    /// Writes one line, in one `write(2)` (no fsync: it survives a killed
    /// process, like the simulator's journal).
    pub fn record(&mut self, weights: &StepWeights) -> io::Result<()> {
        use std::fmt::Write as _;
        self.line.clear();
        // Writing to a String cannot fail.
        let _ = write!(
            self.line,
            "{},{},{}",
            weights.episode, weights.step, weights.system_version
        );
        for w in &weights.weights {
            let _ = write!(self.line, ",{w}");
        }
        self.line.push('\n');
        self.file.write_all(self.line.as_bytes())
    }
}

/// A weights log that does not read.
#[derive(Debug, thiserror::Error)]
pub enum WeightsLogError {
    /// The file could not be read.
    #[error("reading {path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// Why.
        source: io::Error,
    },
    /// A complete line is not a weights line.
    #[error("{path}, line {line}: {why}")]
    Malformed {
        /// The file.
        path: String,
        /// Its line number, from 1.
        line: usize,
        /// What is wrong.
        why: String,
    },
}

/// Reads a log written by [`WeightsLog`], ordered by (episode, step), the
/// last line of each step kept. A missing file is no weights (a learner
/// that is no mixture writes none).
pub fn read_weights(path: &Path) -> Result<Vec<StepWeights>, WeightsLogError> {
    let io_error = |source| WeightsLogError::Io {
        path: path.display().to_string(),
        source,
    };
    let file = match File::open(path) {
        Ok(file) => file,
        Err(e) if e.kind() == io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(io_error(e)),
    };
    let mut steps = BTreeMap::new();
    let mut reader = BufReader::new(file);
    let mut line = String::new();
    for number in 1.. {
        line.clear();
        if reader.read_line(&mut line).map_err(io_error)? == 0 {
            break;
        }
        let Some(text) = line.strip_suffix('\n') else {
            // The last line, cut short by a kill: never a whole table's.
            break;
        };
        let weights = parse_line(text).map_err(|why| WeightsLogError::Malformed {
            path: path.display().to_string(),
            line: number,
            why,
        })?;
        steps.insert((weights.episode, weights.step), weights);
    }
    Ok(steps.into_values().collect())
}

fn parse_line(text: &str) -> Result<StepWeights, String> {
    let mut fields = text.split(',');
    let mut next = |name: &str| fields.next().ok_or_else(|| format!("no {name}"));
    let episode = next("episode")?;
    let step = next("step")?;
    let version = next("system version")?;
    let weights = fields
        .map(|w| match w.parse::<f64>() {
            Ok(w) if w.is_finite() => Ok(w),
            _ => Err(format!("{w:?} is not a weight")),
        })
        .collect::<Result<Vec<_>, _>>()?;
    if weights.is_empty() {
        return Err("no weights".into());
    }
    Ok(StepWeights {
        episode: episode
            .parse()
            .map_err(|_| format!("{episode:?} is not an episode"))?,
        step: step
            .parse()
            .map_err(|_| format!("{step:?} is not a step"))?,
        system_version: version
            .parse()
            .map_err(|_| format!("{version:?} is not a version"))?,
        weights,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp_dir(name: &str) -> std::path::PathBuf {
        let dir =
            std::env::temp_dir().join(format!("colearn-weights-log-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn at(episode: u64, step: u32, weights: &[f64]) -> StepWeights {
        StepWeights {
            episode,
            step,
            system_version: 3,
            weights: weights.to_vec(),
        }
    }

    #[test]
    fn a_log_reads_back_in_order_with_the_last_line_of_each_step() {
        let dir = temp_dir("order");
        let path = dir.join("weights.csv");
        let mut log = WeightsLog::append(&path).unwrap();
        log.record(&at(0, 0, &[0.25, 0.75])).unwrap();
        log.record(&at(1, 0, &[0.5, 0.5])).unwrap();
        drop(log);
        // A restarted learner appends, and publishes step (0, 1) twice.
        let mut log = WeightsLog::append(&path).unwrap();
        log.record(&at(0, 1, &[0.1, 0.9])).unwrap();
        log.record(&at(0, 1, &[0.2, 0.8])).unwrap();
        drop(log);
        assert_eq!(
            read_weights(&path).unwrap(),
            vec![
                at(0, 0, &[0.25, 0.75]),
                at(0, 1, &[0.2, 0.8]),
                at(1, 0, &[0.5, 0.5])
            ]
        );
        // Bit for bit: `{}` prints the shortest string that parses back.
        let third = 1.0 / 3.0;
        let mut log = WeightsLog::append(&path).unwrap();
        log.record(&at(2, 0, &[third, 1.0 - third])).unwrap();
        assert_eq!(
            read_weights(&path).unwrap()[3].weights,
            [third, 1.0 - third]
        );
    }

    #[test]
    fn a_cut_last_line_is_dropped_and_a_bad_line_is_an_error() {
        let dir = temp_dir("bad");
        let path = dir.join("weights.csv");
        std::fs::write(&path, "0,0,1,0.5,0.5\n0,1,1,0.2").unwrap();
        assert_eq!(
            read_weights(&path).unwrap(),
            vec![at(0, 0, &[0.5, 0.5]).with_version(1)]
        );
        std::fs::write(&path, "0,0,1,0.5,NaN\n").unwrap();
        let e = read_weights(&path).unwrap_err().to_string();
        assert!(e.contains("line 1") && e.contains("not a weight"), "{e}");
        std::fs::write(&path, "0,0,1\n").unwrap();
        assert!(read_weights(&path).is_err());
        assert_eq!(read_weights(&dir.join("none.csv")).unwrap(), []);
    }

    impl StepWeights {
        fn with_version(mut self, version: u64) -> Self {
            self.system_version = version;
            self
        }
    }
}
