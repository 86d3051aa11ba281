//! The artifact file format: round trips and every kind of bad file.

use dynamics::Baseline;
use dynamics::artifact::{self, HEADER_LEN, inspect};
use dynamics::{
    ArcParams, Artifact, ArtifactError, ArtifactKind, GENE_COUNT, Gait, Grid, Repertoire,
};
use serde::{Deserialize, Serialize};
use std::fs;
use std::path::{Path, PathBuf};

/// A fresh directory for one test under cargo's per-target temporary dir.
fn scratch(test: &str) -> PathBuf {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("dynamics-artifact")
        .join(test);
    let _ = fs::remove_dir_all(&dir);
    fs::create_dir_all(&dir).unwrap();
    dir
}

fn repertoire() -> Repertoire {
    let grid = Grid::default();
    let gaits = [[1.0, 0.5], [-2.0, 3.0], [0.3, -4.5]]
        .iter()
        .enumerate()
        .map(|(i, &d)| Gait {
            genes: std::array::from_fn(|g| ((g + i) % GENE_COUNT) as f64 / GENE_COUNT as f64),
            cell: grid.cell_of(d).unwrap(),
            fitness: 10.0 - i as f64,
            displacement: d,
            yaw_change: -0.2 * i as f64,
            arc: ArcParams::new(0.4 + i as f64, 0.1, -1.0),
            arc_fit_loss: 1e-3,
            lifespan_steps: 400,
            electrical_cost: 3.5,
            baseline: Some(Baseline::single(
                d,
                ArcParams::new(0.4 + i as f64, 0.1, -1.0),
                1e-3,
            )),
        })
        .collect();
    Repertoire::new(grid, gaits).unwrap()
}

/// A second artifact kind, to check kinds are told apart.
#[derive(Debug, PartialEq, Serialize, Deserialize)]
struct FakeBasis {
    values: Vec<f64>,
}

impl Artifact for FakeBasis {
    const KIND: ArtifactKind = ArtifactKind::DistortionBasis;
    const FORMAT_VERSION: u32 = 1;
}

/// The repertoire type at a newer format version than the one on disk.
#[derive(Debug, Serialize, Deserialize)]
struct RepertoireV3(Repertoire);

impl Artifact for RepertoireV3 {
    const KIND: ArtifactKind = ArtifactKind::Repertoire;
    const FORMAT_VERSION: u32 = 3;
}

fn saved(test: &str) -> (PathBuf, Vec<u8>) {
    let path = scratch(test).join("repertoire.clrn");
    repertoire().save(&path).unwrap();
    let bytes = fs::read(&path).unwrap();
    (path, bytes)
}

/// The error's message names the file.
fn assert_names_file(error: &ArtifactError, path: &Path) {
    let text = error.to_string();
    assert!(text.contains(&path.display().to_string()), "{text}");
}

#[test]
fn round_trip_is_exact_and_leaves_no_temporary_file() {
    let dir = scratch("round_trip");
    let path = dir.join("repertoire.clrn");
    let original = repertoire();
    original.save(&path).unwrap();
    let loaded = Repertoire::load(&path).unwrap();
    assert_eq!(loaded, original);
    // The cell index was rebuilt on load.
    for gait in original.gaits() {
        assert_eq!(loaded.gait_at(gait.cell), Some(gait));
    }
    // Saving again replaces the file atomically; only it is left.
    original.save(&path).unwrap();
    let entries: Vec<_> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(entries, vec![std::ffi::OsString::from("repertoire.clrn")]);
    // The header.
    let header = inspect(&path).unwrap();
    assert_eq!(header.kind, Some(ArtifactKind::Repertoire));
    assert_eq!(
        header.format_version,
        <Repertoire as Artifact>::FORMAT_VERSION
    );
    assert_eq!(
        header.payload_len as usize + HEADER_LEN,
        fs::metadata(&path).unwrap().len() as usize
    );
    let bytes = fs::read(&path).unwrap();
    assert_eq!(&bytes[..8], b"CLRNREPT");
    // Deterministic: the same value gives the same bytes.
    assert_eq!(artifact::encode(&original, &path).unwrap(), bytes);
}

#[test]
#[cfg(target_os = "linux")]
fn a_dead_savers_temporary_file_is_removed_and_a_live_ones_kept() {
    let dir = scratch("stale_temporaries");
    let path = dir.join("e.episode");
    repertoire().save(&path).unwrap();
    // A pid no process has (above Linux's pid_max limit of 2^22).
    let dead = dir.join(".e.episode.tmp-4194399-0");
    let live = dir.join(format!(".e.episode.tmp-{}-7", std::process::id()));
    let not_ours = dir.join(".notes.tmp-x");
    for f in [&dead, &live, &not_ours] {
        fs::write(f, b"half written").unwrap();
    }
    assert_eq!(artifact::remove_stale_temporaries(&dir).unwrap(), 1);
    assert!(!dead.exists() && live.exists() && not_ours.exists() && path.exists());
}

#[test]
fn other_kinds_round_trip() {
    let path = scratch("other_kinds").join("basis.clrn");
    let basis = FakeBasis {
        values: vec![1.0, -2.5, 3.25],
    };
    artifact::save(&basis, &path).unwrap();
    assert_eq!(artifact::load::<FakeBasis>(&path).unwrap(), basis);
}

#[test]
fn truncated_file_is_refused() {
    let (path, bytes) = saved("truncated");
    for keep in [
        bytes.len() - 1,
        bytes.len() / 2,
        HEADER_LEN,
        HEADER_LEN - 1,
        5,
        0,
    ] {
        fs::write(&path, &bytes[..keep]).unwrap();
        let error = Repertoire::load(&path).unwrap_err();
        assert!(
            matches!(error, ArtifactError::Truncated { .. }),
            "keep {keep}: {error}"
        );
        assert!(error.to_string().contains("truncated"), "{error}");
        assert_names_file(&error, &path);
    }
}

#[test]
fn trailing_bytes_are_refused() {
    let (path, mut bytes) = saved("trailing");
    bytes.extend_from_slice(b"junk");
    fs::write(&path, &bytes).unwrap();
    let error = Repertoire::load(&path).unwrap_err();
    assert!(
        matches!(error, ArtifactError::TrailingBytes { .. }),
        "{error}"
    );
    assert_names_file(&error, &path);
}

#[test]
fn corrupted_payload_is_refused() {
    let (path, bytes) = saved("corrupted");
    for offset in [HEADER_LEN, HEADER_LEN + 17, bytes.len() - 1] {
        let mut bad = bytes.clone();
        bad[offset] ^= 0x40;
        fs::write(&path, &bad).unwrap();
        let error = Repertoire::load(&path).unwrap_err();
        assert!(
            matches!(error, ArtifactError::ChecksumMismatch { .. }),
            "{error}"
        );
        assert!(error.to_string().contains("corrupted"), "{error}");
        assert_names_file(&error, &path);
    }
    // A corrupted checksum field is caught the same way.
    let mut bad = bytes.clone();
    bad[21] ^= 0x01;
    fs::write(&path, &bad).unwrap();
    assert!(matches!(
        Repertoire::load(&path),
        Err(ArtifactError::ChecksumMismatch { .. })
    ));
}

#[test]
fn not_an_artifact_is_refused() {
    let (path, mut bytes) = saved("not_an_artifact");
    bytes[0] = b'X';
    fs::write(&path, &bytes).unwrap();
    let error = Repertoire::load(&path).unwrap_err();
    assert!(
        matches!(error, ArtifactError::NotAnArtifact { .. }),
        "{error}"
    );
    assert!(
        error.to_string().contains("not a colearn artifact"),
        "{error}"
    );
    assert_names_file(&error, &path);
    fs::write(&path, "index,cell_x\n").unwrap();
    assert!(matches!(
        Repertoire::load(&path),
        Err(ArtifactError::NotAnArtifact { .. })
    ));
}

#[test]
fn wrong_kind_is_refused() {
    let (path, _) = saved("wrong_kind");
    let error = artifact::load::<FakeBasis>(&path).unwrap_err();
    assert!(
        matches!(
            error,
            ArtifactError::WrongKind {
                expected: ArtifactKind::DistortionBasis,
                found: ArtifactKind::Repertoire,
                ..
            }
        ),
        "{error}"
    );
    assert!(
        error
            .to_string()
            .contains("holds a repertoire, expected a distortion basis"),
        "{error}"
    );
    assert_names_file(&error, &path);
    // An unknown tag.
    let mut bytes = fs::read(&path).unwrap();
    bytes[4..8].copy_from_slice(b"ZZZZ");
    fs::write(&path, &bytes).unwrap();
    let error = Repertoire::load(&path).unwrap_err();
    assert!(
        matches!(error, ArtifactError::UnknownKind { .. }),
        "{error}"
    );
    assert!(error.to_string().contains("ZZZZ"), "{error}");
}

#[test]
fn wrong_version_is_refused() {
    let (path, _) = saved("wrong_version");
    let error = artifact::load::<RepertoireV3>(&path).unwrap_err();
    assert!(
        matches!(
            error,
            ArtifactError::UnsupportedVersion {
                found: 2,
                supported: 3,
                ..
            }
        ),
        "{error}"
    );
    assert!(
        error
            .to_string()
            .contains("format version 2, this build reads version 3"),
        "{error}"
    );
    assert_names_file(&error, &path);
}

#[test]
fn payload_that_breaks_invariants_is_refused() {
    // Two gaits in one cell, written with a valid checksum.
    #[derive(Serialize)]
    struct Raw<'a> {
        grid: Grid,
        gaits: Vec<&'a Gait>,
    }
    let good = repertoire();
    let raw = Raw {
        grid: *good.grid(),
        gaits: vec![&good.gaits()[0], &good.gaits()[0]],
    };
    let payload = postcard::to_allocvec(&raw).unwrap();
    let mut bytes = b"CLRNREPT".to_vec();
    bytes.extend_from_slice(&2u32.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    bytes.extend_from_slice(&payload);
    let path = scratch("invariants").join("repertoire.clrn");
    fs::write(&path, &bytes).unwrap();
    let error = Repertoire::load(&path).unwrap_err();
    assert!(matches!(error, ArtifactError::Invalid { .. }), "{error}");
    assert!(error.to_string().contains("both occupy cell"), "{error}");
    assert_names_file(&error, &path);
}

#[test]
fn a_format_1_repertoire_is_refused_with_the_upgrade_command_and_read_for_upgrading() {
    // Format 1: the gaits without their baselines.
    #[derive(Serialize)]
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
    let good = repertoire();
    let gaits: Vec<GaitV1> = good
        .gaits()
        .iter()
        .map(|g| GaitV1 {
            genes: g.genes,
            cell: g.cell,
            fitness: g.fitness,
            displacement: g.displacement,
            yaw_change: g.yaw_change,
            arc: g.arc,
            arc_fit_loss: g.arc_fit_loss,
            lifespan_steps: g.lifespan_steps,
            electrical_cost: g.electrical_cost,
        })
        .collect();
    let payload = postcard::to_allocvec(&(*good.grid(), gaits)).unwrap();
    let mut bytes = b"CLRNREPT".to_vec();
    bytes.extend_from_slice(&1u32.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    bytes.extend_from_slice(&payload);
    let path = scratch("format1").join("repertoire.clrn");
    fs::write(&path, &bytes).unwrap();
    let error = Repertoire::load(&path).unwrap_err();
    assert!(error.to_string().contains("colearn baseline"), "{error}");
    assert_names_file(&error, &path);
    let old = Repertoire::load_unmeasured(&path).unwrap();
    assert_eq!(old.len(), good.len());
    assert!(old.gaits().iter().all(|g| g.baseline.is_none()));
    assert_eq!(old.gaits()[1].genes, good.gaits()[1].genes);
}

#[test]
fn payload_that_does_not_decode_is_refused() {
    let payload = [0xffu8; 3];
    let mut bytes = b"CLRNREPT".to_vec();
    bytes.extend_from_slice(&1u32.to_le_bytes());
    bytes.extend_from_slice(&(payload.len() as u64).to_le_bytes());
    bytes.extend_from_slice(&crc32fast::hash(&payload).to_le_bytes());
    bytes.extend_from_slice(&payload);
    let path = scratch("undecodable").join("repertoire.clrn");
    fs::write(&path, &bytes).unwrap();
    let error = Repertoire::load(&path).unwrap_err();
    assert!(matches!(error, ArtifactError::Decode { .. }), "{error}");
    assert_names_file(&error, &path);
}

#[test]
fn missing_file_and_missing_directory_are_io_errors() {
    let dir = scratch("missing");
    let path = dir.join("nothing.clrn");
    let error = Repertoire::load(&path).unwrap_err();
    assert!(matches!(error, ArtifactError::Io { .. }), "{error}");
    assert_names_file(&error, &path);
    let nowhere = dir.join("no-such-dir").join("r.clrn");
    let error = repertoire().save(&nowhere).unwrap_err();
    assert!(matches!(error, ArtifactError::Io { .. }), "{error}");
    assert_names_file(&error, &nowhere);
}

/// Every single-bit flip and every truncation of a file gives an error (and
/// never a panic).
#[test]
fn no_bit_flip_or_truncation_loads() {
    let (path, bytes) = saved("exhaustive");
    for offset in 0..bytes.len() {
        for bit in [0x01u8, 0x80] {
            let mut bad = bytes.clone();
            bad[offset] ^= bit;
            assert!(
                artifact::decode::<Repertoire>(&bad, &path).is_err(),
                "flip at {offset}"
            );
        }
    }
    for keep in 0..bytes.len() {
        assert!(
            artifact::decode::<Repertoire>(&bytes[..keep], &path).is_err(),
            "keep {keep}"
        );
    }
}

/// A save that fails at the rename (the target is a directory) reports the
/// file, removes its temporary file and leaves the target alone.
#[test]
fn failed_save_cleans_up() {
    let dir = scratch("failed_save");
    let target = dir.join("occupied");
    fs::create_dir(&target).unwrap();
    fs::write(target.join("keep"), b"x").unwrap();
    let error = repertoire().save(&target).unwrap_err();
    assert!(matches!(error, ArtifactError::Io { .. }), "{error}");
    assert_names_file(&error, &target);
    let entries: Vec<_> = fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(entries, vec![std::ffi::OsString::from("occupied")]);
    assert_eq!(fs::read(target.join("keep")).unwrap(), b"x");
}

#[test]
fn an_adaptation_system_with_a_non_finite_parameter_is_refused() {
    use dynamics::{AdaptationSystem, ClusterModel, GpParams, RepertoireId, Representation};
    let params = |w: f64| GpParams {
        weights: vec![w, 0.1],
        length_scales: vec![1.0, 2.0],
        signal_variance: 0.1,
        noise_variance: 0.01,
    };
    let system = |w: f64| AdaptationSystem {
        version: 1,
        representation: Representation::Displacement,
        alpha: 1.0,
        kept_repertoire: RepertoireId(1),
        basis: 2,
        priors: 3,
        large_threshold: 30,
        clusters: vec![ClusterModel {
            episodes: 2,
            interactions: 30,
            refitted: true,
            prior_sample: 0,
            params: vec![params(0.5), params(w)],
        }],
        assignment: vec![],
        log_posterior: 0.0,
        sweeps: 1,
        seed: 0,
    };
    let dir = scratch("system_nan");
    let good = dir.join("good.sys");
    artifact::save(&system(0.2), &good).unwrap();
    assert_eq!(
        artifact::load::<AdaptationSystem>(&good).unwrap(),
        system(0.2)
    );
    // As a file (or the adaptation-system service) would bring it.
    let bad = dir.join("bad.sys");
    let bytes = artifact::encode(&system(f64::NAN), &bad).unwrap();
    let err = artifact::decode::<AdaptationSystem>(&bytes, &bad).unwrap_err();
    assert!(matches!(err, ArtifactError::Invalid { .. }), "{err}");
}
