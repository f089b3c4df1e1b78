//! Recorder throughput on small messages: `record()` from one thread into the writer thread,
//! zstd chunks, until `finish()` has written and renamed the file. Baseline in the same run:
//! the same messages into a `Vec` (what the copy alone costs).

use std::time::Duration;

use criterion::{BatchSize, Criterion, Throughput, criterion_group, criterion_main};
use lunar_targeting::record::{Recorder, RecorderOptions, SessionInfo};

const N: usize = 100_000;

fn telemetry_payload(i: usize) -> Vec<u8> {
    lunar_proto::encode(&lunar_proto::ConvergenceTelemetryMsg::V1(lunar_proto::ConvergenceTelemetry {
        header: lunar_proto::Header { proto_version: 1, sequence: i as u64, stamp_ns: 1, source: "bench".into() },
        request_id: "req-0001".into(),
        iteration: i as u32,
        residual_norm: 1e-3 / (i as f64 + 1.0),
        tolerance_ratio: 0.5,
        step_norm: 1e-4,
        function_evaluations: 3 * i as u32,
        jacobian_evaluations: i as u32,
    }))
    .unwrap()
}

fn recorder(c: &mut Criterion) {
    let payloads: Vec<Vec<u8>> = (0..64).map(telemetry_payload).collect();
    let dir = std::env::temp_dir().join(format!("lt-record-bench-{}", std::process::id()));
    let mut g = c.benchmark_group("recorder");
    g.throughput(Throughput::Elements(N as u64));
    g.sample_size(10).measurement_time(Duration::from_secs(10));
    g.bench_function("100k telemetry messages, record + finish", |b| {
        b.iter_batched(
            || {
                let options = RecorderOptions {
                    dir: dir.clone(),
                    flush_interval: Duration::from_secs(1),
                    channel_capacity: N + 16,
                    chunk_size_bytes: 1 << 20,
                    max_session_bytes: u64::MAX,
                };
                let info = SessionInfo {
                    session_id: "bench".into(),
                    clock_mode: "wall".into(),
                    config_toml: String::new(),
                    started_unix_ns: 0,
                };
                Recorder::start(&options, &info).unwrap()
            },
            |r| {
                for i in 0..N {
                    r.record("lunar/v1/targeting/feedback/req-0001", Some(i as i64), &payloads[i % 64]);
                }
                let path = r.finish().unwrap();
                assert_eq!(r.dropped(), 0);
                std::fs::remove_file(path).unwrap();
            },
            BatchSize::PerIteration,
        )
    });
    g.bench_function("baseline: 100k copies into a Vec", |b| {
        b.iter(|| {
            let mut v = Vec::with_capacity(N);
            for i in 0..N {
                v.push(("lunar/v1/targeting/feedback/req-0001".to_string(), payloads[i % 64].clone()));
            }
            v
        })
    });
    g.finish();
}

criterion_group!(benches, recorder);
criterion_main!(benches);
