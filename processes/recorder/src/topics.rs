//! Topic filters for `--topics`: which services to record or replay.
//!
//! A pattern is a topic name (`hexapod/gait/feet`) or a prefix ending in `*`
//! (`hexapod/diag/*`, `hexapod/*`). No patterns means every topic.

/// A list of topic patterns.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct TopicFilter {
    patterns: Vec<String>,
}

impl TopicFilter {
    /// Matches every topic.
    pub fn all() -> Self {
        Self::default()
    }

    /// From patterns; empty strings are ignored, so `--topics ""` means all.
    pub fn new<I, S>(patterns: I) -> Self
    where
        I: IntoIterator<Item = S>,
        S: AsRef<str>,
    {
        Self {
            patterns: patterns
                .into_iter()
                .map(|p| p.as_ref().trim().to_string())
                .filter(|p| !p.is_empty())
                .collect(),
        }
    }

    /// Whether `topic` is selected.
    pub fn matches(&self, topic: &str) -> bool {
        self.patterns.is_empty()
            || self.patterns.iter().any(|p| match p.strip_suffix('*') {
                Some(prefix) => topic.starts_with(prefix),
                None => topic == p,
            })
    }

    /// True when no pattern is given.
    pub fn is_all(&self) -> bool {
        self.patterns.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn exact_and_prefix_patterns() {
        let f = TopicFilter::new(["hexapod/gait/feet", "hexapod/diag/*"]);
        assert!(f.matches("hexapod/gait/feet"));
        assert!(!f.matches("hexapod/gait/feet2"));
        assert!(f.matches("hexapod/diag/ik"));
        assert!(!f.matches("hexapod/ik/joints"));
        assert!(TopicFilter::all().matches("anything"));
        assert!(TopicFilter::new([""]).is_all());
    }
}
