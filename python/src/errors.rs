//! Rust errors as Python exceptions: `ValueError` for input Python gave
//! (mismatched lengths, a NaN, an unknown gait; an argument of the wrong
//! type is PyO3's `TypeError`), `ColearnError` for everything the
//! libraries refuse (a truncated file, a system of other priors), each with
//! the Rust error's whole message (its causes joined by ": ").

use pyo3::PyErr;
use pyo3::exceptions::{PyException, PyValueError};

pyo3::create_exception!(
    colearn,
    ColearnError,
    PyException,
    "What colearn's Rust code refused: a file that does not load, an artifact of other inputs, a \
     clustering that failed. The message is the Rust error's, with its causes."
);

/// `e` and its causes, as one line.
fn chain(e: &(dyn std::error::Error + 'static)) -> String {
    let mut message = e.to_string();
    let mut source = e.source();
    while let Some(cause) = source {
        let text = cause.to_string();
        if !message.contains(&text) {
            message.push_str(": ");
            message.push_str(&text);
        }
        source = cause.source();
    }
    message
}

/// A library's error as `ColearnError`.
pub(crate) fn colearn(e: impl std::error::Error + 'static) -> PyErr {
    ColearnError::new_err(chain(&e))
}

/// An `anyhow` error (its whole chain) as `ColearnError`.
pub(crate) fn colearn_any(e: &anyhow::Error) -> PyErr {
    ColearnError::new_err(format!("{e:#}"))
}

/// Bad input from Python, as `ValueError`.
pub(crate) fn value(message: impl Into<String>) -> PyErr {
    PyValueError::new_err(message.into())
}

/// A learner's refusal: `ValueError` for what the caller gave (an unknown
/// gait, a non-finite observation, a missing arc, a full episode),
/// `ColearnError` for the rest.
pub(crate) fn learn(e: learner_proc::LearnError) -> PyErr {
    use learner_proc::LearnError as E;
    match e {
        E::UnknownGait { .. }
        | E::NotFinite(..)
        | E::ArcNotFinite(_)
        | E::NoArc(_)
        | E::Full(_) => value(e.to_string()),
        other => colearn(other),
    }
}
