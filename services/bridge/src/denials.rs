//! Counting what zenoh's access control drops.
//!
//! zenoh 1.10 has no counter of its ACL's decisions in its API (only behind its `stats` feature,
//! through the admin space); it says each decision in a trace line of its access-control module,
//! with the peer's zenoh id, and at the first decision for a key its subject (the certificate's
//! common name, the user name). This tracing layer listens to that module only, counts the
//! denied puts per peer, and keeps each peer's description for the bridge to log once.

use std::collections::BTreeMap;
use std::sync::{Arc, Mutex};
use tracing::field::{Field, Visit};
use tracing_subscriber::filter::Targets;
use tracing_subscriber::layer::{Context, Layer};

/// The module whose trace lines are the ACL's decisions.
pub const ACL_TARGET: &str = "zenoh::net::routing::interceptor::access_control";

/// One peer's denied puts.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Denied {
    /// What zenoh said of the peer's first session denied (interface, certificate common name or
    /// user name, link, zenoh id).
    pub who: String,
    /// The key of its first denied put.
    pub first_key: String,
    pub puts: u64,
    /// Whether the bridge has logged it.
    pub logged: bool,
}

#[derive(Debug, Default)]
struct Book {
    /// Per peer: its certificate's common name or user name, else its zenoh id.
    denied: BTreeMap<String, Denied>,
    /// What zenoh said of each zenoh id.
    who: BTreeMap<String, String>,
    /// Sessions that authenticated but match no listed peer (zenoh denies them everything),
    /// and how many of them the bridge has logged.
    unlisted: Vec<String>,
    unlisted_logged: usize,
}

/// Denied puts per peer, shared between the layer and the bridge.
#[derive(Debug, Clone, Default)]
pub struct Denials(Arc<Mutex<Book>>);

thread_local! {
    /// The key whose permissions zenoh is caching on this thread: its decision lines then are
    /// not messages dropped.
    static CACHING: std::cell::RefCell<Option<String>> = const { std::cell::RefCell::new(None) };
}

/// The peer's name in zenoh's words for it: `CertCommonName(laptop)`, `Username(laptop)`.
fn peer_name(who: &str) -> Option<&str> {
    ["CertCommonName(", "Username("].iter().find_map(|tag| who.split(tag).nth(1)?.split(')').next())
}

impl Denials {
    /// The layer to add to the process's tracing subscriber.
    pub fn layer<S: tracing::Subscriber + for<'a> tracing_subscriber::registry::LookupSpan<'a>>(
        &self,
    ) -> impl Layer<S> {
        DenialLayer { denials: self.clone() }.with_filter(acl_filter())
    }

    /// Peers denied since the last call, to log once each.
    pub fn newly_denied(&self) -> Vec<(String, Denied)> {
        let mut book = self.0.lock().unwrap_or_else(|e| e.into_inner());
        book.denied
            .iter_mut()
            .filter(|(_, d)| !d.logged)
            .map(|(peer, d)| {
                d.logged = true;
                (peer.clone(), d.clone())
            })
            .collect()
    }

    /// Sessions that match no listed peer, since the last call.
    pub fn newly_unlisted(&self) -> Vec<String> {
        let mut book = self.0.lock().unwrap_or_else(|e| e.into_inner());
        let new = book.unlisted[book.unlisted_logged..].to_vec();
        book.unlisted_logged = book.unlisted.len();
        new
    }

    /// Sessions that matched no listed peer, in all.
    pub fn unlisted(&self) -> usize {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).unlisted.len()
    }

    pub fn snapshot(&self) -> BTreeMap<String, Denied> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).denied.clone()
    }

    /// Read one of zenoh's ACL lines: count it if it is an ingress put dropped.
    pub fn observe(&self, line: &str) {
        // "ACL (ingress): caching permissions for `{key}` ...", then one decision line per
        // message kind (query, reply, put, …, declare liveliness subscriber) for that key.
        if let Some(rest) = line.strip_prefix("ACL (ingress): caching permissions for `") {
            let key = rest.split('`').next().unwrap_or("").to_string();
            CACHING.with(|c| *c.borrow_mut() = Some(key));
            return;
        }
        // "{zid} did not match any configured ACL subject. Default permission …": a session
        // that authenticated (a certificate of the CA) but is not a listed peer.
        if let Some((zid, _)) = line.split_once(" did not match any configured ACL subject") {
            self.0.lock().unwrap_or_else(|e| e.into_inner()).unlisted.push(zid.to_string());
            return;
        }
        // "{zid} on {subject} is (un)authorized to {message} on {key}" at a decision,
        // "Using cached result: {zid} is (un)authorized to {message} on {key}" from the cache.
        let (cached, body) = match line.strip_prefix("Using cached result: ") {
            Some(body) => (true, body),
            None => (false, line),
        };
        let Some((head, rest)) =
            body.split_once(" is unauthorized to ").or_else(|| body.split_once(" is authorized to "))
        else {
            return;
        };
        let Some((message, key)) = rest.split_once(" on ") else { return };
        let (zid, who) = head.split_once(" on ").map_or((head, None), |(z, w)| (z, Some(w)));
        let caching = !cached && CACHING.with(|c| c.borrow().as_deref() == Some(key));
        if caching && message.starts_with("Declare Liveliness Subscriber") {
            CACHING.with(|c| *c.borrow_mut() = None);
        }
        let mut book = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(w) = who {
            book.who.entry(zid.to_string()).or_insert_with(|| w.to_string());
        }
        if caching || message != "Put (ingress)" || !body.contains(" is unauthorized to ") {
            return;
        }
        let who = book.who.get(zid).cloned().unwrap_or_default();
        let peer = peer_name(&who).map_or_else(|| format!("zid {zid}"), str::to_string);
        let d = book.denied.entry(peer).or_default();
        d.puts += 1;
        if d.first_key.is_empty() {
            d.first_key = key.to_string();
            d.who = who;
        }
    }
}

fn acl_filter() -> Targets {
    Targets::new().with_target(ACL_TARGET, tracing::Level::TRACE)
}

struct DenialLayer {
    denials: Denials,
}

struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            self.0 = format!("{value:?}");
        }
    }
}

impl<S: tracing::Subscriber> Layer<S> for DenialLayer {
    fn on_event(&self, event: &tracing::Event<'_>, _: Context<'_, S>) {
        let mut m = Message(String::new());
        event.record(&mut m);
        self.denials.observe(&m.0);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dropped_puts_are_counted_per_peer_and_cache_decisions_are_not() {
        let d = Denials::default();
        let who = "Interface(lo)+CertCommonName(dash)+Transport(Tls)+d1a2";
        // zenoh caching its decisions for a key: no message dropped.
        d.observe("ACL (ingress): caching permissions for `quadvtc/r1/velocity_command` ...");
        d.observe(&format!("d1a2 on {who} is unauthorized to Query (ingress) on quadvtc/r1/velocity_command"));
        d.observe(&format!("d1a2 on {who} is unauthorized to Put (ingress) on quadvtc/r1/velocity_command"));
        d.observe(&format!(
            "d1a2 on {who} is unauthorized to Declare Liveliness Subscriber (ingress) on quadvtc/r1/velocity_command"
        ));
        assert!(d.snapshot().is_empty());
        // Two puts dropped from the cache, one decided afresh; one allowed; another kind.
        d.observe("Using cached result: d1a2 is unauthorized to Put (ingress) on quadvtc/r1/velocity_command/dash");
        d.observe("Using cached result: d1a2 is unauthorized to Put (ingress) on quadvtc/r1/velocity_command/dash");
        d.observe(&format!("d1a2 on {who} is unauthorized to Put (ingress) on quadvtc/r1/velocity_command/laptop"));
        d.observe("Using cached result: d1a2 is authorized to Put (ingress) on quadvtc/r1/velocity_command/dash");
        d.observe("Using cached result: ff01 is unauthorized to Declare Subscriber (ingress) on quadvtc/*/estimate");
        // A second session of the same peer counts under the same name.
        d.observe("ACL (ingress): caching permissions for `quadvtc/r1/x` ...");
        d.observe("e3e3 on Interface(lo)+CertCommonName(dash)+Transport(Tls)+e3e3 is unauthorized to Put (ingress) on quadvtc/r1/x");
        d.observe("Using cached result: e3e3 is unauthorized to Put (ingress) on quadvtc/r1/velocity_command/dash");
        let s = d.snapshot();
        assert_eq!(s.keys().collect::<Vec<_>>(), ["dash"]);
        assert_eq!(s["dash"].puts, 4);
        assert_eq!(s["dash"].who, who);
        assert_eq!(s["dash"].first_key, "quadvtc/r1/velocity_command/dash");
        assert_eq!(d.newly_denied().len(), 1);
        assert!(d.newly_denied().is_empty(), "logged once");
        d.observe(
            "77ab did not match any configured ACL subject. Default permission `Deny` will be applied on all messages",
        );
        assert_eq!((d.unlisted(), d.newly_unlisted()), (1, vec!["77ab".to_string()]));
        assert!(d.newly_unlisted().is_empty());
    }
}
