use super::*;

fn ep(id: i64) -> EpisodeFacts {
    EpisodeFacts {
        id,
        source_name: format!("ep{id:02}.hdf5"),
        batch: "b1".into(),
        frame_count: 100,
        ..Default::default()
    }
}

#[test]
fn the_latest_stage_reached_is_the_state() {
    let mut e = ep(1);
    assert_eq!(e.state(), EpisodeState::Unassigned);
    e.route = Some(Route::AutoAccepted);
    assert_eq!(e.state(), EpisodeState::Submitted, "accepted on its pre-label counts as labelled");
    e.route = None;
    e.annotations = 1;
    e.in_progress = 1;
    assert_eq!(e.state(), EpisodeState::InProgress, "someone still working on it");
    e.in_progress = 0;
    assert_eq!(e.state(), EpisodeState::Submitted);
    e.item = Some(ItemStatus::Open);
    assert_eq!(e.state(), EpisodeState::Submitted, "an open item is not reconciled");
    e.item = Some(ItemStatus::Resolved);
    assert_eq!(e.state(), EpisodeState::Reconciled);
    e.exported = true;
    assert_eq!(e.state(), EpisodeState::Exported);
}

#[test]
fn every_filter_narrows_and_none_passes_all() {
    let mut a = ep(1);
    a.annotators = vec!["ann".into(), "ann2".into()];
    a.annotations = 2;
    a.outcome = Some(false);
    a.causes = vec!["grasp".into()];
    a.item = Some(ItemStatus::Open);
    a.task = Some("Pick the RED cube".into());
    let mut b = ep(2);
    b.batch = "b2".into();
    b.skipped = Some("camera dead".into());
    let mut c = ep(3);
    c.excluded = Some("wrong task".into());
    c.outcome = Some(true);
    let all = [a, b, c];
    let ids = |f: &Filter| all.iter().filter(|e| f.matches(e)).map(|e| e.id).collect::<Vec<_>>();
    assert_eq!(ids(&Filter::default()), [1, 2, 3]);
    assert_eq!(ids(&Filter { batch: Some("b2".into()), ..Default::default() }), [2]);
    assert_eq!(ids(&Filter { state: Some(EpisodeState::Submitted), ..Default::default() }), [1]);
    assert_eq!(ids(&Filter { state: Some(EpisodeState::Unassigned), ..Default::default() }), [2, 3]);
    assert_eq!(ids(&Filter { outcome: Some(true), ..Default::default() }), [3]);
    assert_eq!(ids(&Filter { outcome: Some(false), ..Default::default() }), [1]);
    assert_eq!(ids(&Filter { cause: Some("grasp".into()), ..Default::default() }), [1]);
    assert_eq!(ids(&Filter { cause: Some("timeout".into()), ..Default::default() }), Vec::<i64>::new());
    assert_eq!(ids(&Filter { flag: Some("skipped".into()), ..Default::default() }), [2]);
    assert_eq!(ids(&Filter { flag: Some("excluded".into()), ..Default::default() }), [3]);
    assert_eq!(ids(&Filter { flag: Some("any".into()), ..Default::default() }), [2, 3]);
    assert_eq!(ids(&Filter { annotator: Some("ann2".into()), ..Default::default() }), [1]);
    assert_eq!(ids(&Filter { annotator: Some("an".into()), ..Default::default() }), Vec::<i64>::new(), "whole names");
    assert_eq!(ids(&Filter { disagreement: Some("open".into()), ..Default::default() }), [1]);
    assert_eq!(ids(&Filter { disagreement: Some("resolved".into()), ..Default::default() }), Vec::<i64>::new());
    assert_eq!(ids(&Filter { text: Some("red".into()), ..Default::default() }), [1], "task text, any case");
    assert_eq!(ids(&Filter { text: Some("EP03".into()), ..Default::default() }), [3], "source name, any case");
    let mut checked = all.clone();
    checked[1].checks = vec![("dropped_frames".into(), 3)];
    let cids = |f: &Filter| checked.iter().filter(|e| f.matches(e)).map(|e| e.id).collect::<Vec<_>>();
    assert_eq!(cids(&Filter { check: Some("dropped_frames".into()), ..Default::default() }), [2]);
    assert_eq!(cids(&Filter { check: Some("any".into()), ..Default::default() }), [2]);
    assert_eq!(cids(&Filter { check: Some("blur".into()), ..Default::default() }), Vec::<i64>::new());
    let both = Filter { batch: Some("b1".into()), flag: Some("any".into()), ..Default::default() };
    assert_eq!(ids(&both), [3], "filters combine with and");
}

#[test]
fn sorting_is_stable_by_id_and_reverses() {
    let mut rows: Vec<EpisodeFacts> = (1..=4).map(ep).collect();
    rows[0].frame_count = 300;
    rows[2].frame_count = 50;
    rows[1].prelabel = Some(("clf".into(), true, 0.9));
    rows[3].prelabel = Some(("clf".into(), false, 0.4));
    sort(&mut rows, "frames", false);
    assert_eq!(rows.iter().map(|e| e.id).collect::<Vec<_>>(), [3, 2, 4, 1], "ties in id order");
    sort(&mut rows, "frames", true);
    assert_eq!(rows.iter().map(|e| e.id).collect::<Vec<_>>(), [1, 4, 2, 3]);
    sort(&mut rows, "confidence", true);
    assert_eq!(rows.iter().map(|e| e.id).collect::<Vec<_>>(), [2, 4, 3, 1], "no pre-label sorts last");
    sort(&mut rows, "id", false);
    assert_eq!(rows.iter().map(|e| e.id).collect::<Vec<_>>(), [1, 2, 3, 4]);
}

#[test]
fn pages_cut_the_sorted_list() {
    let rows: Vec<EpisodeFacts> = (1..=7).map(ep).collect();
    let (p, total) = page(rows.clone(), 2, 3);
    assert_eq!((p.iter().map(|e| e.id).collect::<Vec<_>>(), total), (vec![4, 5, 6], 7));
    let (p, _) = page(rows.clone(), 3, 3);
    assert_eq!(p.iter().map(|e| e.id).collect::<Vec<_>>(), [7]);
    assert!(page(rows, 4, 3).0.is_empty(), "past the end: nothing, not the last page");
}
