//! What the annotate page needs to resume an assignment besides the assignment itself — its
//! draft, its submitted record, its view analytics, its latest submit and an open send-back —
//! read in one statement, and what the quality gates read besides the record in another:
//! each statement through the SQLite driver is a round trip to its connection's thread, and
//! these were eight of the loop's forty-one (docs/benchmarks.md, "Annotation loop").

use super::assignments::LatestSubmission;
use super::{Json, SendBack, Store, StoreError, with_pool};
use crate::domain::status::{AssignmentStatus, SubmitStatus};
use crate::domain::tier1::Route;
use crate::domain::views::ViewStats;

/// An assignment's state beyond its row.
#[derive(Clone, Debug, PartialEq)]
pub struct AssignmentState {
    /// The last autosaved draft (JSON text).
    pub draft: Option<String>,
    /// The accepted record (JSON text).
    pub annotation: Option<String>,
    /// View analytics so far (all zero before the first heartbeat).
    pub views: ViewStats,
    /// The latest submit, accepted or rejected.
    pub latest: Option<LatestSubmission>,
    /// A reviewer's send-back still to answer (the assignment is in progress again).
    pub send_back: Option<SendBack>,
}

/// The `assignment_views` columns of a left join (all null: no heartbeat yet).
#[derive(sqlx::FromRow)]
struct ViewCols {
    displayed: Option<Json<std::collections::BTreeMap<String, Vec<[i64; 2]>>>>,
    active_ms: Option<i64>,
    speeds: Option<Json<Vec<f64>>>,
    seeks: Option<i64>,
    first_input_ms: Option<i64>,
    heartbeats: Option<i64>,
    type_ms: Option<Json<crate::domain::effort::TypeTimes>>,
}

const VIEW_COLS: &str = "v.displayed, v.active_ms, v.speeds, v.seeks, v.first_input_ms, v.heartbeats, v.type_ms";

impl ViewCols {
    /// The totals, as [`Store::views`] gives them.
    fn stats(self) -> ViewStats {
        match (self.displayed, self.active_ms, self.speeds, self.seeks, self.heartbeats, self.type_ms) {
            (Some(displayed), Some(active_ms), Some(speeds), Some(seeks), Some(heartbeats), Some(type_ms)) => {
                ViewStats {
                    displayed: displayed.into_inner(),
                    active_ms,
                    speeds: speeds.into_inner(),
                    seeks,
                    first_input_ms: self.first_input_ms,
                    heartbeats,
                    type_ms: type_ms.into_inner(),
                }
            }
            _ => ViewStats::default(),
        }
    }
}

#[derive(sqlx::FromRow)]
struct Row {
    status: AssignmentStatus,
    draft: Option<String>,
    annotation: Option<String>,
    submit_status: Option<SubmitStatus>,
    submit_gates: Option<Json<Vec<crate::domain::gates::Gate>>>,
    send_back: Option<i64>,
    #[sqlx(flatten)]
    views: ViewCols,
}

/// What the quality gates judge besides the record and the protocol, as the store holds it.
#[derive(Clone, Debug, PartialEq)]
pub struct GateReads {
    /// The assignment's view analytics.
    pub views: ViewStats,
    /// The episode's best pre-label's success call (as [`Store::prelabel`]).
    pub prelabel_success: Option<bool>,
    /// Where tier 1 routed the episode (as [`Store::episode_route`]).
    pub route: Option<Route>,
}

#[derive(sqlx::FromRow)]
struct GateRow {
    prelabel_success: Option<bool>,
    route: Option<Route>,
    #[sqlx(flatten)]
    views: ViewCols,
}

impl Store {
    /// The state of assignment `id` beyond its row ([`AssignmentState`]), as [`Store::draft`],
    /// [`Store::annotation`], [`Store::views`], [`Store::latest_submission`] and
    /// [`Store::open_send_back`] would read it, in one statement (the send-back's details in a
    /// second one, only when there is one).
    pub async fn assignment_state(&self, id: i64) -> Result<AssignmentState, StoreError> {
        let sql = format!(
            "select a.status, a.draft, \
                   (select n.record from annotations n where n.assignment_id = a.id) as annotation, \
                   (select s.status from submissions s where s.assignment_id = a.id order by s.id desc limit 1) as submit_status, \
                   (select s.gates from submissions s where s.assignment_id = a.id order by s.id desc limit 1) as submit_gates, \
                   (select b.id from send_backs b where b.assignment_id = a.id order by b.id desc limit 1) as send_back, \
                   {VIEW_COLS} from assignments a left join assignment_views v on v.assignment_id = a.id where a.id = $1"
        );
        let r: Row = with_pool!(self, |pool| sqlx::query_as(&sql).bind(id).fetch_one(pool).await?);
        let latest = match (r.submit_status, r.submit_gates) {
            (Some(status), Some(gates)) => Some(LatestSubmission { status, gates }),
            _ => None,
        };
        let send_back = match r.send_back {
            Some(_) if r.status == AssignmentStatus::InProgress => self.open_send_back(id).await?,
            _ => None,
        };
        let views = r.views.stats();
        Ok(AssignmentState { draft: r.draft, annotation: r.annotation, views, latest, send_back })
    }

    /// What the gates of a submit to assignment `assignment_id` on episode `episode_id` read
    /// besides the record ([`GateReads`]), in one statement.
    pub async fn gate_reads(&self, assignment_id: i64, episode_id: i64) -> Result<GateReads, StoreError> {
        let sql = format!(
            "select (select p.success from prelabels p where p.episode_id = $2 and p.judges_success \
             order by p.confidence desc, p.id limit 1) as prelabel_success, \
             (select r.route from episode_routes r where r.episode_id = $2) as route, {VIEW_COLS} \
             from (select 1 as one) x left join assignment_views v on v.assignment_id = $1"
        );
        let r: GateRow =
            with_pool!(self, |pool| sqlx::query_as(&sql).bind(assignment_id).bind(episode_id).fetch_one(pool).await?);
        Ok(GateReads { views: r.views.stats(), prelabel_success: r.prelabel_success, route: r.route })
    }
}
