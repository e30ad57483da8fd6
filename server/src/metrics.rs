//! Prometheus metrics: request counts and latency histograms by route, the database pool,
//! build info. Hand-rolled text exposition (format 0.0.4): a few maps behind a mutex are all
//! this needs, and each process reports its own figures, as Prometheus scrapes them. The
//! middleware that records requests and the `/metrics` endpoint are in `http/metrics.rs`.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::sync::Mutex;

/// Upper bounds of the latency histogram buckets, in seconds.
const BUCKETS: [f64; 14] = [0.0005, 0.001, 0.0025, 0.005, 0.01, 0.025, 0.05, 0.1, 0.25, 0.5, 1.0, 2.5, 5.0, 10.0];

#[derive(Default)]
struct Histogram {
    counts: [u64; BUCKETS.len()],
    sum: f64,
    count: u64,
}

/// One (route, method)'s figures.
#[derive(Default)]
struct Series {
    by_status: BTreeMap<u16, u64>,
    latency: Histogram,
}

/// Per-process request metrics: route → method → figures, behind one lock. A request of a
/// series seen before allocates nothing.
#[derive(Default)]
pub struct Metrics {
    series: Mutex<BTreeMap<String, BTreeMap<String, Series>>>,
}

impl Metrics {
    /// Records one finished request.
    pub fn observe(&self, method: &str, route: &str, status: u16, seconds: f64) {
        let Ok(mut m) = self.series.lock() else { return };
        if !m.contains_key(route) {
            m.insert(route.to_owned(), BTreeMap::new());
        }
        let Some(by_method) = m.get_mut(route) else { return };
        if !by_method.contains_key(method) {
            by_method.insert(method.to_owned(), Series::default());
        }
        let Some(series) = by_method.get_mut(method) else { return };
        *series.by_status.entry(status).or_default() += 1;
        let h = &mut series.latency;
        for (i, le) in BUCKETS.iter().enumerate() {
            if seconds <= *le {
                h.counts[i] += 1;
            }
        }
        h.sum += seconds;
        h.count += 1;
    }

    /// The text exposition of everything recorded, plus the pool and build figures given.
    pub fn render(&self, pool: crate::db::PoolStats, backend: &str) -> String {
        let mut out = String::new();
        out.push_str("# HELP cairn_build_info Build and backend of this process.\n# TYPE cairn_build_info gauge\n");
        let _ = writeln!(out, "cairn_build_info{{version=\"{}\",backend=\"{backend}\"}} 1", env!("CARGO_PKG_VERSION"));
        out.push_str("# HELP cairn_db_pool_connections Database pool connections by state.\n# TYPE cairn_db_pool_connections gauge\n");
        let _ = writeln!(out, "cairn_db_pool_connections{{state=\"idle\"}} {}", pool.idle);
        let _ = writeln!(out, "cairn_db_pool_connections{{state=\"in_use\"}} {}", pool.size.saturating_sub(pool.idle));
        out.push_str(
            "# HELP cairn_db_pool_max_connections Configured pool size.\n# TYPE cairn_db_pool_max_connections gauge\n",
        );
        let _ = writeln!(out, "cairn_db_pool_max_connections {}", pool.max);
        out.push_str("# HELP cairn_http_requests_total HTTP requests by method, route and status.\n# TYPE cairn_http_requests_total counter\n");
        let Ok(m) = self.series.lock() else { return out };
        for (route, by_method) in m.iter() {
            for (method, series) in by_method {
                for (status, n) in &series.by_status {
                    let _ = writeln!(
                        out,
                        "cairn_http_requests_total{{method=\"{}\",route=\"{}\",status=\"{status}\"}} {n}",
                        esc(method),
                        esc(route)
                    );
                }
            }
        }
        out.push_str("# HELP cairn_http_request_duration_seconds Request latency by method and route.\n# TYPE cairn_http_request_duration_seconds histogram\n");
        for (route, by_method) in m.iter() {
            for (method, series) in by_method {
                let h = &series.latency;
                let labels = format!("method=\"{}\",route=\"{}\"", esc(method), esc(route));
                for (i, le) in BUCKETS.iter().enumerate() {
                    let _ = writeln!(
                        out,
                        "cairn_http_request_duration_seconds_bucket{{{labels},le=\"{le}\"}} {}",
                        h.counts[i]
                    );
                }
                let _ = writeln!(out, "cairn_http_request_duration_seconds_bucket{{{labels},le=\"+Inf\"}} {}", h.count);
                let _ = writeln!(out, "cairn_http_request_duration_seconds_sum{{{labels}}} {}", h.sum);
                let _ = writeln!(out, "cairn_http_request_duration_seconds_count{{{labels}}} {}", h.count);
            }
        }
        out
    }
}

/// Escapes a label value (backslash, quote, newline).
fn esc(v: &str) -> String {
    v.replace('\\', "\\\\").replace('"', "\\\"").replace('\n', "\\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_buckets_are_cumulative() {
        let m = Metrics::default();
        m.observe("GET", "/x", 200, 0.003);
        m.observe("GET", "/x", 200, 0.2);
        m.observe("GET", "/x", 404, 20.0);
        let text = m.render(crate::db::PoolStats { size: 3, idle: 1, max: 8 }, "sqlite");
        assert!(text.contains("cairn_http_requests_total{method=\"GET\",route=\"/x\",status=\"200\"} 2"));
        assert!(text.contains("route=\"/x\",le=\"0.0025\"} 0"));
        assert!(text.contains("route=\"/x\",le=\"0.005\"} 1"));
        assert!(text.contains("route=\"/x\",le=\"0.25\"} 2"));
        assert!(text.contains("route=\"/x\",le=\"+Inf\"} 3"));
        assert!(text.contains("cairn_db_pool_connections{state=\"in_use\"} 2"));
    }
}
