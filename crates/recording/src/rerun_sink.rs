//! The [`Sink`] that streams into a Rerun `.rrd` file, through Rerun's
//! logging SDK (`re_sdk`: the `rerun` crate without its viewer, data
//! loaders and store, which a writer needs none of).

use std::path::Path;

use re_sdk::{RecordingStream, RecordingStreamBuilder};
use re_sdk_types::archetypes::{Arrows2D, LineStrips2D, Points2D, Scalars, TextLog};
use re_sdk_types::components::TextLogLevel;

use crate::{Level, Rgba, Sink, Xy};

/// A Rerun recording that could not be written.
#[derive(Debug, thiserror::Error)]
pub enum RerunError {
    /// The recording stream or its file failed.
    #[error("rerun: {0}")]
    Stream(#[from] re_sdk::RecordingStreamError),
    /// The file could not be flushed.
    #[error("rerun: writing the recording: {0}")]
    Flush(#[from] re_sdk::sink::SinkFlushError),
}

/// Streams a recording into an `.rrd` file (written as it goes: a viewer
/// opening the file mid-run sees what is there).
#[derive(Debug)]
pub struct RerunSink {
    stream: RecordingStream,
}

impl RerunSink {
    /// Creates `path` (replacing it) for application `application`.
    pub fn create(application: &'static str, path: &Path) -> Result<Self, RerunError> {
        let stream = RecordingStreamBuilder::new(application).save(path)?;
        Ok(Self { stream })
    }
}

fn f32s(points: &[Xy]) -> Vec<[f32; 2]> {
    points.iter().map(|p| [p[0] as f32, p[1] as f32]).collect()
}

impl Sink for RerunSink {
    type Error = RerunError;

    fn set_step(&mut self, run_step: u64, episode: u64) {
        self.stream.disable_timeline("fleet_time");
        self.stream
            .set_time_sequence("step", i64::try_from(run_step).unwrap_or(i64::MAX));
        self.stream
            .set_time_sequence("episode", i64::try_from(episode).unwrap_or(i64::MAX));
    }

    fn set_fleet_time(&mut self, seconds: f64) {
        self.stream.reset_time();
        self.stream.set_duration_secs("fleet_time", seconds);
    }

    fn strips(
        &mut self,
        path: &str,
        strips: &[&[Xy]],
        color: Rgba,
        radius: f32,
        fixed: bool,
    ) -> Result<(), RerunError> {
        let strips = LineStrips2D::new(strips.iter().map(|s| f32s(s)))
            .with_colors([color])
            .with_radii([radius]);
        if fixed {
            self.stream.log_static(path, &strips)?;
        } else {
            self.stream.log(path, &strips)?;
        }
        Ok(())
    }

    fn points(
        &mut self,
        path: &str,
        points: &[Xy],
        color: Rgba,
        radius: f32,
    ) -> Result<(), RerunError> {
        Ok(self.stream.log(
            path,
            &Points2D::new(f32s(points))
                .with_colors([color])
                .with_radii([radius]),
        )?)
    }

    fn arrow(&mut self, path: &str, origin: Xy, vector: Xy, color: Rgba) -> Result<(), RerunError> {
        Ok(self.stream.log(
            path,
            &Arrows2D::from_vectors(f32s(&[vector]))
                .with_origins(f32s(&[origin]))
                .with_colors([color]),
        )?)
    }

    fn scalar(&mut self, path: &str, value: f64) -> Result<(), RerunError> {
        Ok(self.stream.log(path, &Scalars::new([value]))?)
    }

    fn text(&mut self, path: &str, text: &str, level: Level) -> Result<(), RerunError> {
        let level = match level {
            Level::Info => TextLogLevel::INFO,
            Level::Warn => TextLogLevel::WARN,
        };
        Ok(self
            .stream
            .log(path, &TextLog::new(text).with_level(level))?)
    }

    fn flush(&mut self) -> Result<(), RerunError> {
        Ok(self.stream.flush_blocking()?)
    }
}
