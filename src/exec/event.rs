//! SCXML event descriptors: a transition's `event="A B.c"` matches an event whose name equals a
//! descriptor or starts with it followed by `.` (token prefixes); `*` matches every event.

/// True if the event name is matched by one descriptor (W3C SCXML 3.12.1).
pub fn descriptor_matches(descriptor: &str, event: &str) -> bool {
    let descriptor = descriptor.strip_suffix(".*").unwrap_or(descriptor);
    let descriptor = descriptor.strip_suffix('.').unwrap_or(descriptor);
    if descriptor == "*" {
        return true;
    }
    match event.strip_prefix(descriptor) {
        Some(rest) => rest.is_empty() || rest.starts_with('.'),
        None => false,
    }
}

/// True if any of a transition's descriptors matches the event.
pub fn any_matches(descriptors: &[String], event: &str) -> bool {
    descriptors.iter().any(|d| descriptor_matches(d, event))
}

/// A well-formed event name or descriptor: dot-separated tokens of letters, digits, `_` and `-`
/// (a descriptor may also be `*` or end in `.*`).
pub fn is_valid_descriptor(descriptor: &str) -> bool {
    if descriptor == "*" {
        return true;
    }
    let body = descriptor.strip_suffix(".*").unwrap_or(descriptor);
    is_valid_event_name(body)
}

/// A well-formed event name: dot-separated non-empty tokens of letters, digits, `_` and `-`.
pub fn is_valid_event_name(name: &str) -> bool {
    !name.is_empty()
        && name.split('.').all(|token| {
            !token.is_empty()
                && token
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn prefixes_match_whole_tokens_only() {
        assert!(descriptor_matches("PSM1", "PSM1.arrived"));
        assert!(descriptor_matches("PSM1.arrived", "PSM1.arrived"));
        assert!(descriptor_matches("PSM1.*", "PSM1.fault"));
        assert!(descriptor_matches("done.state", "done.state.open_jaws"));
        assert!(descriptor_matches("*", "anything.at.all"));
        assert!(!descriptor_matches("PSM", "PSM1.arrived"));
        assert!(!descriptor_matches("PSM1.arrived", "PSM1.arrive"));
        assert!(!descriptor_matches("PSM1.arrived.late", "PSM1.arrived"));
        assert!(!descriptor_matches("PSM2", "PSM1.arrived"));
    }

    #[test]
    fn names_are_checked() {
        assert!(is_valid_descriptor("bowl.granted.PSM1"));
        assert!(is_valid_descriptor("PSM1.*"));
        assert!(!is_valid_descriptor("PSM1..arrived"));
        assert!(!is_valid_descriptor("PSM1 arrived"));
        assert!(!is_valid_event_name("*"));
    }
}
