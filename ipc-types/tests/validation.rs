//! Receipt checks: every malformed message is a typed error, never a panic.

use ipc_types::*;

const EXPECTED: Expected = Expected {
    robot_id: 3,
    episode: 10,
    min_step: 5,
    gait_count: 753,
};

fn header(step: u32) -> MessageHeader {
    MessageHeader::new(3, 10, step, 0)
}

fn interaction() -> Interaction {
    Interaction {
        header: header(5),
        dx: 0.1,
        dy: -0.02,
        yaw_change: 0.3,
        arc_v: 0.4,
        arc_omega: 0.06,
        arc_phi: -0.1,
        gait: 752,
        collided: 1,
        reserved: [0; 3],
    }
}

fn table(n: usize) -> (PredictionTableHeader, Vec<GaitPrediction>) {
    let header = PredictionTableHeader {
        header: header(6),
        gait_count: n as u32,
        mixture_weight_count: 2,
        system_version: 0,
        variance: ipc_types::TableVariance::Model as u32,
        reserved: 0,
    };
    let entries = (0..n)
        .map(|i| GaitPrediction {
            mean_dx: i as f64 * 1e-3,
            mean_dy: 0.01,
            var_dx: 0.0,
            var_dy: 1e-4,
            turn: -0.1,
        })
        .collect();
    (header, entries)
}

#[test]
fn well_formed_messages_pass() {
    let state = RobotState {
        header: header(5),
        x: 1.0,
        y: -2.0,
        theta: 0.5,
    };
    assert_eq!(state.validate(&EXPECTED), Ok(()));
    assert_eq!(interaction().validate(&EXPECTED), Ok(()));
    let command = Command {
        header: header(7),
        gait: 0,
        reserved: 0,
    };
    assert_eq!(command.validate(&EXPECTED), Ok(()));
    let (head, entries) = table(753);
    assert_eq!(head.validate(&entries, &EXPECTED), Ok(()));
    let health = Health::new(
        header(6),
        42,
        ProcessRole::Learner,
        ProcessState::Running,
        5,
    );
    assert_eq!(health.validate(&EXPECTED), Ok(()));
    // A later episode is accepted: the receiver is behind.
    let mut later = command;
    later.header.episode = 11;
    later.header.step = 0;
    assert_eq!(later.validate(&EXPECTED), Ok(()));
}

#[test]
fn another_robots_message_is_refused() {
    let mut message = interaction();
    message.header.robot_id = 4;
    assert_eq!(
        message.validate(&EXPECTED),
        Err(ValidationError::WrongRobot {
            expected: 3,
            got: 4
        })
    );
}

#[test]
fn stale_steps_and_episodes_are_refused() {
    let mut message = interaction();
    message.header.step = 4;
    assert!(matches!(
        message.validate(&EXPECTED),
        Err(ValidationError::Stale { step: 4, .. })
    ));
    message.header.step = 100;
    message.header.episode = 9;
    assert!(matches!(
        message.validate(&EXPECTED),
        Err(ValidationError::Stale { episode: 9, .. })
    ));
}

#[test]
fn nan_and_infinity_are_refused() {
    let mut message = interaction();
    message.dy = f64::NAN;
    assert!(matches!(
        message.validate(&EXPECTED),
        Err(ValidationError::NotFinite { field: "dy", .. })
    ));
    let state = RobotState {
        header: header(5),
        x: 0.0,
        y: 0.0,
        theta: f64::INFINITY,
    };
    assert!(matches!(
        state.validate(&EXPECTED),
        Err(ValidationError::NotFinite { field: "theta", .. })
    ));
    let (head, mut entries) = table(753);
    entries[400].turn = f64::NAN;
    assert!(matches!(
        head.validate(&entries, &EXPECTED),
        Err(ValidationError::NotFinite { field: "turn", .. })
    ));
}

#[test]
fn unknown_gaits_are_refused() {
    let mut message = interaction();
    message.gait = 753;
    assert_eq!(
        message.validate(&EXPECTED),
        Err(ValidationError::UnknownGait {
            gait: 753,
            gait_count: 753
        })
    );
    let command = Command {
        header: header(5),
        gait: u32::MAX,
        reserved: 0,
    };
    assert!(matches!(
        command.validate(&EXPECTED),
        Err(ValidationError::UnknownGait { .. })
    ));
}

#[test]
fn a_table_not_the_repertoires_size_is_refused() {
    let (head, entries) = table(752);
    assert!(matches!(
        head.validate(&entries, &EXPECTED),
        Err(ValidationError::TableLength { slice_len: 752, .. })
    ));
    let (mut head, entries) = table(753);
    head.gait_count = 10_000;
    assert!(matches!(
        head.validate(&entries, &EXPECTED),
        Err(ValidationError::TableLength { .. })
    ));
}

#[test]
fn negative_variance_is_refused() {
    let (head, mut entries) = table(753);
    entries[12].var_dx = -1e-9;
    assert!(matches!(
        head.validate(&entries, &EXPECTED),
        Err(ValidationError::NegativeVariance { gait: 12, .. })
    ));
}

#[test]
fn corrupt_flags_and_enumerations_are_refused() {
    let mut message = interaction();
    message.collided = 2;
    assert_eq!(message.collided(), None);
    assert!(matches!(
        message.validate(&EXPECTED),
        Err(ValidationError::InvalidValue {
            field: "collided",
            value: 2
        })
    ));
    let mut health = Health::new(header(6), 1, ProcessRole::Planner, ProcessState::Running, 6);
    health.role = 77;
    assert!(matches!(
        health.validate(&EXPECTED),
        Err(ValidationError::InvalidValue { field: "role", .. })
    ));
    health.role = ProcessRole::Planner as u32;
    health.state = 0;
    assert!(matches!(
        health.validate(&EXPECTED),
        Err(ValidationError::InvalidValue { field: "state", .. })
    ));
    health.state = ProcessState::Running as u32;
    health.last_step = 7;
    assert!(matches!(
        health.validate(&EXPECTED),
        Err(ValidationError::InvalidValue {
            field: "last_step",
            ..
        })
    ));
}

#[test]
fn errors_say_what_is_wrong() {
    let mut message = interaction();
    message.gait = 900;
    let text = message.validate(&EXPECTED).unwrap_err().to_string();
    assert!(text.contains("900") && text.contains("753"), "{text}");
}

#[test]
fn an_interaction_with_reserved_bytes_set_is_refused() {
    assert!(interaction().validate(&EXPECTED).is_ok());
    for byte in 0..3 {
        let mut message = interaction();
        message.reserved[byte] = 1;
        assert!(
            matches!(
                message.validate(&EXPECTED),
                Err(ValidationError::InvalidValue {
                    field: "reserved",
                    ..
                })
            ),
            "reserved byte {byte}"
        );
    }
}

#[test]
fn mixture_weights_are_probabilities_summing_to_one() {
    let head = MixtureWeightsHeader {
        header: header(6),
        system_version: 2,
    };
    assert_eq!(head.validate(&[0.25, 0.7, 0.05], &EXPECTED), Ok(()));
    assert!(matches!(
        head.validate(&[], &EXPECTED),
        Err(ValidationError::InvalidValue { .. })
    ));
    assert!(matches!(
        head.validate(&[0.5, f64::NAN], &EXPECTED),
        Err(ValidationError::NotFinite { .. })
    ));
    assert!(matches!(
        head.validate(&[1.5, -0.5], &EXPECTED),
        Err(ValidationError::OutOfRange { .. })
    ));
    assert!(matches!(
        head.validate(&[0.5, 0.4], &EXPECTED),
        Err(ValidationError::OutOfRange { .. })
    ));
    // Another robot's weights are refused like any other message.
    let mut other = head;
    other.header.robot_id = 4;
    assert!(matches!(
        other.validate(&[1.0], &EXPECTED),
        Err(ValidationError::WrongRobot { .. })
    ));
}
