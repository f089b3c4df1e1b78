//! Answers by query: a late subscriber's remedy.
//!
//! A client that subscribes to a request's ack and result keys and then sends the request can
//! still miss an instant answer (a rejection, a DUPLICATE's stored result): its subscription
//! is declared to the daemon asynchronously, and may arrive after the answer was published.
//! A query has no such race: its reply is routed back to the querier. So the daemon serves,
//! on the same keys it publishes them on, the latest ack and result of each request id:
//!
//! - a `get` on `…/targeting/result/<rid>` is replied at once with the latest result published
//!   there, byte for byte, or, if there is none yet (the request is queued, solving, or not
//!   yet received), held and replied when the daemon publishes it: a long poll, so a client
//!   waits on its query exactly as on a subscription, without a timer;
//! - a `get` on `…/targeting/ack/<rid>` is always held for the *next* ack on that key. A client
//!   sends it before its request: queries and puts travel in one priority lane, so the daemon
//!   holds the query before intake sees the request, and the ack that answers this very send
//!   (ACCEPTED, or DUPLICATE for a resent id) is the one replied. An older ack is never
//!   mistaken for it.
//!
//! An owned exchange's keys have its owner as one more chunk (`…/targeting/result/<owner>/<rid>`,
//! `proto::keys::exchange_id`); they are served alike.
//!
//! Both tables are bounded (oldest first out): a held query that is evicted gets a final with
//! no reply, and the client asks again.

use std::collections::{HashMap, VecDeque};
use std::sync::Mutex;

use zenoh::Wait;
use zenoh::query::Query;

use lunar_proto::keys::Keys;

pub struct AnswerLookup {
    ack_prefix: String,
    result_prefix: String,
    latest_capacity: usize,
    held_capacity: usize,
    state: Mutex<State>,
}

#[derive(Default)]
struct State {
    latest: HashMap<String, Vec<u8>>,
    latest_order: VecDeque<String>,
    held: HashMap<String, Vec<Query>>,
    held_order: VecDeque<String>,
    held_count: usize,
}

impl AnswerLookup {
    /// Remembers the results of `remembered` request ids and holds at most
    /// `held_capacity` unanswered queries.
    pub fn new(keys: &Keys, remembered: usize, held_capacity: usize) -> Self {
        Self {
            ack_prefix: keys.ack(""),
            result_prefix: keys.result(""),
            latest_capacity: remembered.max(1),
            held_capacity: held_capacity.max(1),
            state: Mutex::new(State::default()),
        }
    }

    /// The key expressions to declare queryables on: anonymous (`…/ack/<rid>`) and owned
    /// (`…/ack/<owner>/<rid>`) exchanges.
    pub fn key_exprs(&self) -> [String; 4] {
        let (a, r) = (&self.ack_prefix, &self.result_prefix);
        [format!("{a}*"), format!("{a}*/*"), format!("{r}*"), format!("{r}*/*")]
    }

    fn serves(&self, key: &str) -> bool {
        let concrete = |id: &str| !id.is_empty() && !id.contains(['*', '$']);
        let id_of = |prefix: &str| {
            key.strip_prefix(prefix).is_some_and(|x| {
                let mut chunks = x.split('/');
                chunks.clone().count() <= 2 && chunks.all(concrete)
            })
        };
        id_of(&self.ack_prefix) || id_of(&self.result_prefix)
    }

    fn state(&self) -> std::sync::MutexGuard<'_, State> {
        self.state.lock().unwrap_or_else(|p| p.into_inner())
    }

    /// A query arrived: replied now if answered, else held. Only concrete keys are served
    /// (one request id per query); anything else gets an error reply.
    pub fn on_query(&self, query: Query) {
        let key = query.key_expr().as_str().to_string();
        if !self.serves(&key) {
            let _ = query.reply_err(format!("only concrete ack and result keys are served, not {key}")).wait();
            return;
        }
        let mut s = self.state();
        let latest = if key.starts_with(&self.result_prefix) { s.latest.get(&key) } else { None };
        if let Some(payload) = latest {
            let payload = payload.clone();
            drop(s);
            reply(&query, &key, payload);
            return;
        }
        if s.held_count >= self.held_capacity
            && let Some(oldest) = s.held_order.pop_front()
            && let Some(queries) = s.held.remove(&oldest)
        {
            // Dropped: each gets its final with no reply, and its client asks again.
            s.held_count -= queries.len();
        }
        if !s.held.contains_key(&key) {
            s.held_order.push_back(key.clone());
        }
        s.held.entry(key).or_default().push(query);
        s.held_count += 1;
    }

    /// The daemon published `payload` on `key`: every query held for it is replied, and a
    /// result becomes the key's latest answer.
    pub fn on_published(&self, key: &str, payload: &[u8]) {
        if !self.serves(key) {
            return;
        }
        let held = {
            let mut s = self.state();
            if key.starts_with(&self.result_prefix) && s.latest.insert(key.to_string(), payload.to_vec()).is_none() {
                s.latest_order.push_back(key.to_string());
            }
            while s.latest_order.len() > self.latest_capacity {
                if let Some(old) = s.latest_order.pop_front() {
                    s.latest.remove(&old);
                }
            }
            let held = s.held.remove(key).unwrap_or_default();
            if !held.is_empty() {
                s.held_count -= held.len();
                s.held_order.retain(|k| k != key);
            }
            held
        };
        for query in held {
            reply(&query, key, payload.to_vec());
        }
    }

    /// Queries held now (for tests and housekeeping).
    pub fn held(&self) -> usize {
        self.state().held_count
    }
}

fn reply(query: &Query, key: &str, payload: Vec<u8>) {
    if let Err(e) = query.reply(key.to_string(), payload).wait() {
        tracing::debug!("reply on {key} failed: {e}");
    }
}
