//! A process's command line, built from its typed arguments: each process
//! crate's `Args::to_args` writes its own flags with [`Argv`], so that a
//! supervisor builds the struct and never spells a flag (one round-trip test
//! per process holds `to_args` to its parser).

use std::fmt::Display;
use std::path::Path;

/// The words of a command line after the program's name, in order.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Argv(Vec<String>);

impl Argv {
    /// An empty command line.
    pub fn new() -> Self {
        Self::default()
    }

    /// A bare word (a subcommand).
    pub fn word(mut self, word: &str) -> Self {
        self.0.push(word.to_owned());
        self
    }

    /// `flag value`.
    pub fn value(mut self, flag: &str, value: impl Display) -> Self {
        self.0.push(flag.to_owned());
        self.0.push(value.to_string());
        self
    }

    /// `flag path`.
    pub fn path(self, flag: &str, path: &Path) -> Self {
        self.value(flag, path.display())
    }

    /// `flag value` when there is a value.
    pub fn option(self, flag: &str, value: Option<impl Display>) -> Self {
        match value {
            Some(v) => self.value(flag, v),
            None => self,
        }
    }

    /// `flag path` when there is a path.
    pub fn option_path(self, flag: &str, path: Option<&Path>) -> Self {
        self.option(flag, path.map(Path::display))
    }

    /// `flag` alone when `on`.
    pub fn switch(mut self, flag: &str, on: bool) -> Self {
        if on {
            self.0.push(flag.to_owned());
        }
        self
    }

    /// `flag a,b,c` when there is at least one value (a comma-delimited
    /// list option).
    pub fn list<T: Display>(self, flag: &str, values: &[T]) -> Self {
        if values.is_empty() {
            return self;
        }
        let joined = values
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join(",");
        self.value(flag, joined)
    }

    /// Appends another command line's words (a flattened group of flags).
    pub fn extend(mut self, words: impl IntoIterator<Item = String>) -> Self {
        self.0.extend(words);
        self
    }

    /// The words.
    pub fn into_vec(self) -> Vec<String> {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_and_switches_appear_only_when_set() {
        let argv = Argv::new()
            .word("serve")
            .value("--robot", 3)
            .option("--session", None::<u32>)
            .option_path("--journal", Some(Path::new("/tmp/j")))
            .switch("--poll", false)
            .switch("--no-upload", true)
            .list("--cpus", &[0, 1])
            .list("--none", &[] as &[u32]);
        assert_eq!(
            argv.into_vec(),
            [
                "serve",
                "--robot",
                "3",
                "--journal",
                "/tmp/j",
                "--no-upload",
                "--cpus",
                "0,1"
            ]
        );
    }
}
