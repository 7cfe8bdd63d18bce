//! The message of a panic caught at a boundary (Rapier's step, parry's V-HACD, a pool
//! worker), shared by every module that catches one so that none imports another for it.

/// The message of a caught panic (its `&str` or `String` payload).
pub(crate) fn panic_text(payload: &Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_string()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "a panic without a message".into()
    }
}
