//! The wire layout: sizes, field offsets and type names are what other
//! processes (and other languages) rely on.

use core::mem::offset_of;
use iceoryx2::prelude::ZeroCopySend;
use ipc_types::*;

fn type_name<T: ZeroCopySend + ?Sized>() -> &'static str {
    // SAFETY: only reads the name the derive recorded.
    unsafe { <T as ZeroCopySend>::type_name() }
}

#[test]
fn header_fields_sit_where_the_layout_says() {
    assert_eq!(offset_of!(MessageHeader, timestamp_ns), 0);
    assert_eq!(offset_of!(MessageHeader, sequence), 8);
    assert_eq!(offset_of!(MessageHeader, episode), 16);
    assert_eq!(offset_of!(MessageHeader, robot_id), 24);
    assert_eq!(offset_of!(MessageHeader, step), 28);
}

// Sizes and alignments are asserted at compile time beside each type
// (`const _: () = assert!(...)` in src/); offsets are not, so they are here.

#[test]
fn every_message_starts_with_its_header_and_its_fields_sit_where_the_layout_says() {
    assert_eq!(offset_of!(RobotState, header), 0);
    assert_eq!(offset_of!(Interaction, header), 0);
    assert_eq!(offset_of!(Command, header), 0);
    assert_eq!(offset_of!(PredictionTableHeader, header), 0);
    assert_eq!(offset_of!(PredictionTableHeader, system_version), 40);
    assert_eq!(offset_of!(PredictionTableHeader, variance), 48);
    assert_eq!(offset_of!(Health, header), 0);
    assert_eq!(offset_of!(MixtureWeightsHeader, header), 0);
    assert_eq!(offset_of!(MixtureWeightsHeader, system_version), 32);
    assert_eq!(offset_of!(Interaction, arc_v), 56);
    assert_eq!(offset_of!(Interaction, arc_phi), 72);
    assert_eq!(offset_of!(Interaction, gait), 80);
    assert_eq!(offset_of!(Interaction, collided), 84);
}

#[test]
fn type_names_are_stable_and_distinct() {
    let names = [
        type_name::<MessageHeader>(),
        type_name::<RobotState>(),
        type_name::<Interaction>(),
        type_name::<Command>(),
        type_name::<GaitPrediction>(),
        type_name::<PredictionTableHeader>(),
        type_name::<Health>(),
        type_name::<MixtureWeightsHeader>(),
    ];
    assert_eq!(names[1], "colearn.RobotState.v1");
    // v2: the arc fitted to the path replaced its turn.
    assert_eq!(names[2], "colearn.Interaction.v2");
    assert_eq!(names[7], "colearn.MixtureWeightsHeader.v1");
    assert_eq!(names[4], "colearn.GaitPrediction.v1");
    // v2: the adaptation system's version joined the header; v3: what the
    // entries' variances are (a planner planning with them refuses a v2
    // table, which could not say).
    assert_eq!(names[5], "colearn.PredictionTableHeader.v3");
    for (i, a) in names.iter().enumerate() {
        let version = a.rsplit_once(".v").map(|(_, v)| v);
        assert!(
            a.starts_with("colearn.") && version.is_some_and(|v| v.parse::<u32>().is_ok()),
            "{a}"
        );
        for b in &names[i + 1..] {
            assert_ne!(a, b);
        }
    }
}

#[test]
fn service_names_are_per_robot_and_valid_for_iceoryx2() {
    let names = ServiceNames::for_robot(7);
    assert_eq!(names.topic(Topic::Command), "colearn/robot/7/command");
    assert_eq!(
        names.wake(Topic::PredictionTable),
        "colearn/robot/7/prediction-table/wake"
    );
    let other = ServiceNames::new("colearn-test-123", 8);
    for topic in Topic::ALL {
        assert_ne!(names.topic(topic), other.topic(topic));
        for name in [names.topic(topic), names.wake(topic)] {
            let parsed: Result<iceoryx2::prelude::ServiceName, _> = name.as_str().try_into();
            assert!(parsed.is_ok(), "{name}");
        }
    }
}

#[test]
fn monotonic_clock_moves_forward() {
    let a = monotonic_now_ns();
    let b = monotonic_now_ns();
    assert!(a > 0 && b >= a);
    let mut header = MessageHeader::new(1, 2, 3, 4);
    let stamped = header.timestamp_ns;
    header.stamp_now();
    assert!(header.timestamp_ns >= stamped);
    assert_eq!(header.age_ns(0), 0);
}

#[test]
fn process_roles_and_states_round_trip_through_the_wire() {
    for role in ProcessRole::ALL {
        assert_eq!(ProcessRole::from_wire(role as u32), Some(role));
    }
    for state in ProcessState::ALL {
        assert_eq!(ProcessState::from_wire(state as u32), Some(state));
    }
    assert_eq!(ProcessRole::from_wire(0), None);
    assert_eq!(ProcessState::from_wire(99), None);
}
