//! The repertoire data model, its summary and CSV export.

use dynamics::repertoire::{GRID_CELLS_PER_AXIS, GRID_HALF_EXTENT};
use dynamics::{ArcParams, GENE_COUNT, Gait, Grid, Offer, Repertoire, RepertoireError};

fn gait(displacement: [f64; 2], fitness: f64) -> Gait {
    let grid = Grid::default();
    Gait {
        genes: std::array::from_fn(|i| i as f64 / GENE_COUNT as f64),
        cell: grid.cell_of(displacement).unwrap(),
        fitness,
        displacement,
        yaw_change: 0.1,
        arc: ArcParams::new(0.5, 0.2, 0.3),
        arc_fit_loss: 1e-4,
        lifespan_steps: 400,
        electrical_cost: 12.5,
        baseline: None,
    }
}

#[test]
fn the_paper_grid_has_32_by_32_cells_of_0_3_m() {
    let grid = Grid::default();
    assert_eq!(grid.cells, [GRID_CELLS_PER_AXIS; 2]);
    assert_eq!(grid.cell_count(), 1024);
    let size = grid.cell_size();
    assert!((size[0] - 0.3).abs() < 1e-12 && (size[1] - 0.3).abs() < 1e-12);
    assert_eq!(
        grid.cell_of([-GRID_HALF_EXTENT, -GRID_HALF_EXTENT]),
        Some([0, 0])
    );
    assert_eq!(
        grid.cell_of([GRID_HALF_EXTENT, GRID_HALF_EXTENT]),
        Some([31, 31])
    );
    assert_eq!(grid.cell_of([0.0, 0.0]), Some([16, 16]));
    assert_eq!(grid.cell_of([-0.01, 0.31]), Some([15, 17]));
    assert_eq!(grid.cell_of([4.81, 0.0]), None);
    assert_eq!(grid.cell_of([f64::NAN, 0.0]), None);
    let centre = grid.cell_centre([16, 16]);
    assert!((centre[0] - 0.15).abs() < 1e-12 && (centre[1] - 0.15).abs() < 1e-12);
    assert_eq!(grid.linear_index([3, 2]), Some(2 * 32 + 3));
    assert_eq!(grid.linear_index([32, 0]), None);
    let bad = Grid {
        cells: [0, 32],
        ..Grid::default()
    };
    assert!(bad.validate().is_err());
    assert_eq!(bad.cell_of([0.0, 0.0]), None);
    let huge = Grid {
        cells: [u16::MAX; 2],
        ..Grid::default()
    };
    assert!(matches!(
        huge.validate(),
        Err(RepertoireError::InvalidGrid(_))
    ));
}

#[test]
fn lookups_by_cell_and_index() {
    let gaits = vec![
        gait([1.0, 0.0], 1.0),
        gait([-2.0, 3.0], 2.0),
        gait([0.0, -4.0], 0.5),
    ];
    let repertoire = Repertoire::new(Grid::default(), gaits.clone()).unwrap();
    assert_eq!(repertoire.len(), 3);
    assert_eq!(repertoire.filled_cells(), 3);
    for (i, g) in gaits.iter().enumerate() {
        assert_eq!(repertoire.index_at(g.cell), Some(i));
        assert_eq!(repertoire.gait_at(g.cell), Some(g));
        assert_eq!(repertoire.gait(i), Some(g));
        assert_eq!(repertoire.gait_near(g.displacement), Some(g));
    }
    assert_eq!(repertoire.gait_at([0, 0]), None);
    assert_eq!(repertoire.gait_at([99, 0]), None);
    assert_eq!(repertoire.gait(3), None);
}

#[test]
fn offer_keeps_the_fittest_per_cell_and_the_indices() {
    let mut repertoire = Repertoire::empty(Grid::default()).unwrap();
    assert_eq!(repertoire.offer(gait([1.0, 1.0], 1.0)), Ok(Offer::Added(0)));
    assert_eq!(repertoire.offer(gait([2.0, 2.0], 1.0)), Ok(Offer::Added(1)));
    // Same cell as gait 0, less fit.
    assert_eq!(
        repertoire.offer(gait([1.01, 1.01], 0.5)),
        Ok(Offer::Rejected)
    );
    // Same cell, fitter: replaced in place.
    assert_eq!(
        repertoire.offer(gait([1.02, 1.02], 3.0)),
        Ok(Offer::Replaced {
            index: 0,
            previous_fitness: 1.0
        })
    );
    assert_eq!(repertoire.len(), 2);
    assert_eq!(repertoire.gait(0).unwrap().fitness, 3.0);
    let mut bad = gait([0.0, 0.0], 1.0);
    bad.fitness = f64::NAN;
    assert!(matches!(
        repertoire.offer(bad),
        Err(RepertoireError::InvalidGait { .. })
    ));
    let mut outside = gait([0.0, 0.0], 1.0);
    outside.cell = [40, 0];
    assert!(matches!(
        repertoire.offer(outside),
        Err(RepertoireError::CellOutsideGrid { .. })
    ));
    assert_eq!(repertoire.len(), 2);
}

#[test]
fn invalid_repertoires_are_refused() {
    let grid = Grid::default();
    let duplicate = vec![gait([1.0, 1.0], 1.0), gait([1.01, 1.01], 2.0)];
    assert!(matches!(
        Repertoire::new(grid, duplicate),
        Err(RepertoireError::DuplicateCell {
            first: 0,
            second: 1,
            ..
        })
    ));
    let mut outside = gait([1.0, 1.0], 1.0);
    outside.cell = [0, 32];
    assert!(matches!(
        Repertoire::new(grid, vec![outside]),
        Err(RepertoireError::CellOutsideGrid { index: 0, .. })
    ));
    let mut gene = gait([1.0, 1.0], 1.0);
    gene.genes[5] = 1.5;
    let error = Repertoire::new(grid, vec![gene]).unwrap_err();
    assert!(error.to_string().contains("gene 5 is 1.5"), "{error}");
    let mut nan = gait([1.0, 1.0], 1.0);
    nan.arc.omega = f64::NAN;
    let error = Repertoire::new(grid, vec![nan]).unwrap_err();
    assert!(error.to_string().contains("omega is NaN"), "{error}");
}

#[test]
fn summary_counts_directions_and_ranges() {
    let gaits = vec![
        gait([3.0, 0.5], 1.0),   // forwards
        gait([2.0, -1.9], 2.0),  // forwards (under 45 deg)
        gait([-3.0, 1.0], 0.5),  // backwards
        gait([0.5, 2.0], 1.5),   // left
        gait([-0.2, -4.0], 0.2), // right
        gait([0.05, 0.05], 3.0), // in place
    ];
    let repertoire = Repertoire::new(Grid::default(), gaits).unwrap();
    let summary = repertoire.summary();
    assert_eq!(summary.gait_count, 6);
    assert_eq!(summary.filled_cells, 6);
    assert_eq!(summary.total_cells, 1024);
    let d = summary.directions;
    assert_eq!(
        (d.forwards, d.backwards, d.left, d.right, d.in_place),
        (2, 1, 1, 1, 1)
    );
    let fitness = summary.fitness.unwrap();
    assert_eq!((fitness.min, fitness.max), (0.2, 3.0));
    let dx = summary.dx.unwrap();
    assert_eq!((dx.min, dx.max), (-3.0, 3.0));
    let dy = summary.dy.unwrap();
    assert_eq!((dy.min, dy.max), (-4.0, 2.0));
    assert!((summary.max_distance - 4.0f64.hypot(0.2)).abs() < 1e-12);
    let text = summary.to_string();
    assert!(
        text.contains("gaits: 6 in 6 of 1024 cells (0.6%)"),
        "{text}"
    );
    assert!(
        text.contains("forwards 2, backwards 1, left 1, right 1, in place 1"),
        "{text}"
    );
    assert!(text.contains("fitness: [0.200, 3.000]"), "{text}");

    let empty = Repertoire::empty(Grid::default()).unwrap().summary();
    assert_eq!(empty.gait_count, 0);
    assert!(empty.fitness.is_none());
    assert!(empty.to_string().contains("fitness: -"));
}

#[test]
fn csv_has_a_header_and_one_row_per_gait() {
    let gaits = vec![gait([1.0, 0.0], 1.0), gait([-2.0, 3.0], 2.5)];
    let repertoire = Repertoire::new(Grid::default(), gaits.clone()).unwrap();
    let mut out = Vec::new();
    repertoire.write_csv(&mut out).unwrap();
    let text = String::from_utf8(out).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines.len(), 3);
    let header: Vec<&str> = lines[0].split(',').collect();
    assert_eq!(
        &header[..10],
        [
            "index", "cell_x", "cell_y", "fitness", "dx", "dy", "yaw", "v", "omega", "phi"
        ]
    );
    assert_eq!(header.len(), 10 + GENE_COUNT + 7);
    assert_eq!(header[10 + GENE_COUNT - 1], "gene_23");
    assert_eq!(header[10 + GENE_COUNT], "baseline_dx");
    assert_eq!(header[10 + GENE_COUNT + 6], "spread_dy");
    for (i, line) in lines[1..].iter().enumerate() {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), header.len());
        let g = &gaits[i];
        assert_eq!(fields[0], i.to_string());
        assert_eq!(fields[1].parse::<u16>().unwrap(), g.cell[0]);
        assert_eq!(fields[2].parse::<u16>().unwrap(), g.cell[1]);
        assert_eq!(fields[3].parse::<f64>().unwrap(), g.fitness);
        assert_eq!(fields[4].parse::<f64>().unwrap(), g.displacement[0]);
        assert_eq!(fields[8].parse::<f64>().unwrap(), g.arc.omega);
        // Numbers round-trip exactly.
        assert_eq!(fields[11].parse::<f64>().unwrap(), g.genes[1]);
        // Without a baseline its columns are empty.
        match &g.baseline {
            Some(b) => assert_eq!(
                fields[10 + GENE_COUNT].parse::<f64>().unwrap(),
                b.displacement[0]
            ),
            None => assert_eq!(fields[10 + GENE_COUNT], ""),
        }
    }
    let path = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("dynamics-repertoire.csv");
    repertoire.save_csv(&path).unwrap();
    assert_eq!(std::fs::read_to_string(&path).unwrap(), text);
    let _ = std::fs::remove_file(&path);
}
