//! `lunar-targetd play`: a recorded session's inputs republished onto Zenoh, with their
//! recorded spacing (scaled by `speed`) and a ClockTick stream carrying the recorded timeline,
//! so a live daemon can be exercised by a recorded rig.

use std::time::Duration;

use lunar_proto::{self as proto, keys::Keys};
use tokio::time::Instant;

use super::BusError;
use super::client::Client;
use crate::record::replay::Recording;
use crate::service::DaemonConfig;

#[derive(Clone, Debug)]
pub struct PlayOptions {
    /// Keys to publish under (the live daemon's root and namespace).
    pub keys: Keys,
    /// 2.0 plays twice as fast as recorded.
    pub speed: f64,
    /// ClockTick messages per second of playback (0: none).
    pub clock_hz: f64,
}

#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PlayReport {
    pub inputs_published: usize,
    pub clock_ticks: usize,
}

/// Rewrites a recorded input key for the live keys: the recorded prefix is replaced.
fn retarget(recorded: &Keys, live: &Keys, topic: &str) -> Option<String> {
    if topic == recorded.request() || topic == recorded.cancel() {
        return Some(if topic == recorded.request() { live.request() } else { live.cancel() });
    }
    if let Ok(Some(owner)) = recorded.owner_of(topic) {
        let is_request = topic.starts_with(&format!("{}/", recorded.request()));
        return Some(if is_request { live.request_of(Some(owner)) } else { live.cancel_of(Some(owner)) });
    }
    if topic == recorded.clock() {
        return Some(live.clock());
    }
    let prefix = recorded.nav_state("");
    topic.strip_prefix(&prefix).map(|vehicle| live.nav_state(vehicle))
}

pub async fn play(recording: &Recording, client: &Client, options: &PlayOptions) -> Result<PlayReport, BusError> {
    let config = recording
        .config_toml
        .as_deref()
        .map(DaemonConfig::from_toml)
        .transpose()
        .map_err(|e| BusError::Setup(format!("recorded config: {e}")))?
        .ok_or_else(|| BusError::Setup("the recording has no config attachment".into()))?;
    let recorded_keys = config.keys();
    // An input's concrete key: from its observation (a nav state's, an owned request's), else
    // what its payload and channel tell.
    let observed: std::collections::HashMap<u64, String> = recording
        .messages
        .iter()
        .filter(|m| m.topic == crate::record::OBSERVATION_TOPIC)
        .filter_map(|m| postcard::from_bytes::<crate::service::Observation>(&m.data).ok())
        .filter_map(|o| match o {
            crate::service::Observation::Intake { input_sequence, key: Some(key), .. } => Some((input_sequence, key)),
            _ => None,
        })
        .collect();
    let inputs: Vec<(String, u64, &[u8])> = recording
        .messages
        .iter()
        .filter_map(|m| {
            let key = observed.get(&u64::from(m.sequence)).unwrap_or(&m.key);
            retarget(&recorded_keys, &options.keys, key).map(|k| (k, m.log_time, m.data.as_slice()))
        })
        .collect();
    let Some(t0) = inputs.iter().map(|i| i.1).min() else {
        return Ok(PlayReport { inputs_published: 0, clock_ticks: 0 });
    };
    let speed = if options.speed > 0.0 { options.speed } else { 1.0 };
    let start = Instant::now();
    let at = |log_time: u64| start + Duration::from_secs_f64((log_time - t0) as f64 * 1e-9 / speed);
    let clock_key = options.keys.clock();
    let tick_period = (options.clock_hz > 0.0).then(|| Duration::from_secs_f64(1.0 / options.clock_hz));
    let mut next_tick = start;
    let (mut published, mut ticks) = (0usize, 0usize);
    let publisher_for =
        |key: String| async move { client.session.declare_publisher(key).await.map_err(BusError::zenoh) };
    let clock_publisher = publisher_for(clock_key).await?;
    for (key, log_time, data) in &inputs {
        let due = at(*log_time);
        // Clock ticks that fall before this input, then the input.
        while let Some(period) = tick_period
            && next_tick <= due
        {
            tokio::time::sleep_until(next_tick).await;
            let sim_time_ns = t0 as f64 + (next_tick - start).as_secs_f64() * speed * 1e9;
            let tick = proto::ClockTickMsg::V1(proto::ClockTick {
                header: proto::Header {
                    proto_version: proto::PROTO_VERSION,
                    sequence: ticks as u64,
                    stamp_ns: sim_time_ns as i64,
                    source: "lunar-targetd-play".into(),
                },
                sim_time_ns: sim_time_ns as i64,
            });
            let bytes = proto::encode(&tick).map_err(|e| BusError::Setup(e.to_string()))?;
            clock_publisher.put(bytes).await.map_err(BusError::zenoh)?;
            ticks += 1;
            next_tick += period;
        }
        tokio::time::sleep_until(due).await;
        client.session.put(key.as_str(), data.to_vec()).await.map_err(BusError::zenoh)?;
        published += 1;
    }
    Ok(PlayReport { inputs_published: published, clock_ticks: ticks })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Inputs keep their owner and vehicle when moved to the live daemon's keys.
    #[test]
    fn recorded_input_keys_are_retargeted_with_their_owner_and_vehicle() {
        let (rec, live) = (Keys::new("lunar", Some("rec")).unwrap(), Keys::new("lunar", Some("live")).unwrap());
        assert_eq!(retarget(&rec, &live, &rec.request()), Some(live.request()));
        assert_eq!(retarget(&rec, &live, &rec.request_of(Some("gnc-sim"))), Some(live.request_of(Some("gnc-sim"))));
        assert_eq!(retarget(&rec, &live, &rec.cancel_of(Some("gnc-sim"))), Some(live.cancel_of(Some("gnc-sim"))));
        assert_eq!(retarget(&rec, &live, &rec.nav_state("sc1")), Some(live.nav_state("sc1")));
        assert_eq!(retarget(&rec, &live, &rec.clock()), Some(live.clock()));
        assert_eq!(retarget(&rec, &live, &rec.ack("r1")), None, "outputs are not inputs");
    }
}
