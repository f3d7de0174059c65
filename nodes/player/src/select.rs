//! Which recorded topics are played: `--topics`, `--regex`, `--exclude`, as rosbag2's player
//! decides it (`allow_topic` in rosbag2_transport/player.cpp, Jazzy):
//!
//! 1. a topic matching the exclude regex (whole-name match) is not played;
//! 2. if neither `--topics` nor `--regex` is given, every other topic is played;
//! 3. else a topic is played if it is listed in `--topics`, or matches `--regex`.
//!
//! Service-event topics (`<service>/_service_event`) are played as topics like any other (as
//! rosbag2 does without `--publish-service-requests`), but `--topics` does not restrict them
//! (rosbag2 has `--services` for that); `--regex` and `--exclude` do.

use regex::Regex;

use crate::PlayerError;

/// A topic filter.
#[derive(Debug, Clone, Default)]
pub struct TopicSelection {
    topics: Vec<String>,
    regex: Option<Regex>,
    exclude: Option<Regex>,
}

fn whole(re: &str, what: &str) -> Result<Regex, PlayerError> {
    // std::regex_match in rosbag2: the whole name must match.
    Regex::new(&format!("^(?:{re})$")).map_err(|e| PlayerError::Invalid {
        what: what.to_string(),
        problem: format!("{re:?} is not a regular expression: {e}"),
    })
}

impl TopicSelection {
    /// A selection from the options. Names in `topics` are absolute topic names as recorded (a
    /// name without a leading `/` is taken as absolute, `/` + name, as rclcpp expands it for a
    /// player in the root namespace).
    pub fn new(
        topics: &[String],
        regex: Option<&str>,
        exclude: Option<&str>,
    ) -> Result<Self, PlayerError> {
        let topics = topics
            .iter()
            .map(|t| {
                if t.starts_with('/') {
                    t.clone()
                } else {
                    format!("/{t}")
                }
            })
            .collect();
        Ok(TopicSelection {
            topics,
            regex: regex.map(|r| whole(r, "--regex")).transpose()?,
            exclude: exclude.map(|r| whole(r, "--exclude")).transpose()?,
        })
    }

    /// Whether the recorded topic `name` is played.
    pub fn allows(&self, name: &str, is_service_event: bool) -> bool {
        if self.exclude.as_ref().is_some_and(|re| re.is_match(name)) {
            return false;
        }
        let include = !is_service_event && !self.topics.is_empty();
        if !include && self.regex.is_none() {
            return true;
        }
        if include && self.topics.iter().any(|t| t == name) {
            return true;
        }
        match &self.regex {
            Some(re) => re.is_match(name),
            None => false,
        }
    }

    /// The names given with `--topics` (absolute).
    pub fn listed(&self) -> &[String] {
        &self.topics
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sel(t: &[&str], re: Option<&str>, ex: Option<&str>) -> TopicSelection {
        let t: Vec<String> = t.iter().map(|s| s.to_string()).collect();
        TopicSelection::new(&t, re, ex).unwrap()
    }

    #[test]
    fn rosbag2_rules() {
        let all = sel(&[], None, None);
        assert!(all.allows("/a", false) && all.allows("/s/_service_event", true));
        let t = sel(&["/a", "b"], None, None);
        assert!(t.allows("/a", false) && t.allows("/b", false) && !t.allows("/c", false));
        // --topics does not restrict service events.
        assert!(t.allows("/s/_service_event", true));
        let r = sel(&[], Some("/uav/.*"), None);
        assert!(r.allows("/uav/imu/data", false) && !r.allows("/x/uav/imu", false));
        assert!(!r.allows("/s/_service_event", true));
        let tr = sel(&["/a"], Some("/uav/.*"), None);
        assert!(tr.allows("/a", false) && tr.allows("/uav/link", false) && !tr.allows("/b", false));
        let ex = sel(&["/a", "/b"], None, Some("/b|/uav/.*"));
        assert!(ex.allows("/a", false) && !ex.allows("/b", false));
        let ex = sel(&[], None, Some("/uav/mavlink/.*"));
        assert!(!ex.allows("/uav/mavlink/from", false) && ex.allows("/uav/imu/data", false));
        // The whole name must match (std::regex_match), not a part of it.
        let r = sel(&[], Some("imu"), None);
        assert!(!r.allows("/uav/imu/data", false));
    }

    #[test]
    fn bad_regex_names_the_option() {
        let e = TopicSelection::new(&[], Some("("), None).unwrap_err();
        assert!(e.to_string().contains("--regex"), "{e}");
    }
}
