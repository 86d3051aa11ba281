//! CSV export of an archive: one row per interaction.

use crate::error::ArchiveError;
use crate::store::Archive;
use std::io::Write;

/// The CSV header [`Archive::export_csv`] writes.
pub const CSV_HEADER: &str = "episode,robot,index,gait,dx,dy,yaw,v,omega,phi,collided";

impl Archive {
    /// Writes every interaction as CSV to `out`, in upload order then index
    /// order: [`CSV_HEADER`], then `episode` (32 hex digits), `robot`,
    /// `index`, `gait`, `dx`, `dy`, `yaw` (the yaw change, rad), `v`,
    /// `omega`, `phi` (the fitted arc) and `collided` (0 or 1). Numbers are
    /// written in Rust's shortest round-trip form, so parsing them gives the
    /// stored values exactly. Streams: memory does not grow with the archive.
    /// Returns the number of rows written (without the header).
    pub fn export_csv<W: Write>(&self, out: W) -> Result<u64, ArchiveError> {
        let mut out = std::io::BufWriter::new(out);
        let io = |source| ArchiveError::Export {
            path: self.path().to_path_buf(),
            source,
        };
        writeln!(out, "{CSV_HEADER}").map_err(io)?;
        let mut rows = 0u64;
        self.for_each_interaction(|head, index, x| {
            rows += 1;
            writeln!(
                out,
                "{},{},{},{},{},{},{},{},{},{},{}",
                head.id,
                head.robot,
                index,
                x.gait,
                x.displacement[0],
                x.displacement[1],
                x.yaw_change,
                x.arc.v,
                x.arc.omega,
                x.arc.phi,
                u8::from(x.collided)
            )
            .map_err(io)
        })?;
        out.flush().map_err(io)?;
        Ok(rows)
    }
}
