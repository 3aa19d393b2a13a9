"""Small, scaled-down configurations for two-sample tests of the fast engine against the
reference twin (``gammaswarm/reference.py``).

Each entry is a dict of ``make_params`` overrides. Time is shrunk about 400x from the
paper's (rates ~1/50 per tick instead of ~1/20000; prior (2, 10) instead of (2, 4000);
the high prior 200 = 20 x the prior, as 80000 vs 4000), with the nest made busy enough
that votes and sharing matter: 6 robots, travel 5 ticks, first nest stay uniform on
[1, 20], ``time_scale`` 10, ``c_diss`` 100 and ``t_diss_max`` 50 (t_diss ~24 ticks at
the prior, up to the cap 50 later; t_obs ~300), ``obs_factor`` 6 (with the literal 2
the interarrival estimator is so biased short that scaled-down runs rarely separate
even 2:1 rates). Easy = rates 2:1 with a ring buffer of 30 samples; difficult = 4:3
with a buffer of 200 (both buffers do evict within a run).

On the twin (24 reps, seed 3) nearly every run ends by consensus/opinion well before
``max_ticks`` (at most 1 timeout in 24 per scenario); ``equal_rates`` and
``diss_opinion`` run a fixed horizon (termination none). Twin cost: 2-70 ms per rep.
With 6 robots the vote matters (in dmmd_difficult, removing ballots with message_loss
0.999 moves the median end tick from 7.0e4 to 4.2e4 and the visit split from 1090:240
to 710:350) and so does the warm-up (warmup30 vs dmmd_easy: median end 5.8e3 vs
1.1e4; with warm-up 8 the second visit always goes to the other area).
"""

from __future__ import annotations

EASY = [1 / 50, 1 / 25]
DIFFICULT = [1 / 50, 1 / 37.5]

COMMON = dict(
    n_robots=6,
    travel_ticks=5,
    init_wait_max=20,
    prior_a=2.0,
    prior_b=10.0,
    time_scale=10.0,
    c_diss=100.0,
    t_diss_max=50,
    obs_factor=6.0,
    warmup_samples=8,
    record_every=1000,
    termination="consensus",
)


def _s(**kw) -> dict:
    d = dict(COMMON)
    d.update(kw)
    return d


_EASY = dict(rates=EASY, ci_window=30, max_ticks=60_000)
_DIFF = dict(rates=DIFFICULT, ci_window=200, max_ticks=200_000)
_EASY_CUES = dict(ci_window=30, max_ticks=60_000)   # _EASY without rates: cue_rates replace them
AGREE_CUES = [[1 / 50, 1 / 100], [1 / 25, 1 / 50]]
CONFLICT_CUES = [[1 / 25, 1 / 100], [1 / 100, 1 / 25]]
_HP = dict(prior_b=200.0)          # dmmd_high_prior: 20 x the prior, as in the paper
_BASE = dict(base_t_obs=5.0)       # baseline: initial timer, 1/10 of the safe mean gap

SCENARIOS: dict[str, dict] = {
    # each algorithm, easy (2:1) and difficult (4:3)
    "dmmd_easy": _s(algorithm="dmmd", **_EASY),
    "dmmd_difficult": _s(algorithm="dmmd", **_DIFF),
    "sharing_easy": _s(algorithm="dmmd_sharing", **_EASY),
    "sharing_difficult": _s(algorithm="dmmd_sharing", **_DIFF),
    "high_prior_easy": _s(algorithm="dmmd_high_prior", **(_EASY | dict(max_ticks=100_000)), **_HP),
    "high_prior_difficult": _s(algorithm="dmmd_high_prior", **_DIFF, **_HP),
    "baseline_easy": _s(algorithm="baseline", **_EASY, **_BASE),
    "baseline_difficult": _s(algorithm="baseline", **_DIFF, **_BASE),
    # structure
    "one_robot": _s(algorithm="dmmd", **(_EASY | dict(n_robots=1))),
    "three_areas": _s(algorithm="dmmd", **(_EASY | dict(rates=[1 / 20, 1 / 50, 1 / 25],
                                                         max_ticks=100_000))),
    "swapped": _s(algorithm="dmmd", **(_EASY | dict(rates=[1 / 25, 1 / 50]))),
    "swapped_sharing": _s(algorithm="dmmd_sharing", **(_EASY | dict(rates=[1 / 25, 1 / 50]))),
    "equal_rates": _s(algorithm="dmmd", **(_EASY | dict(rates=[1 / 40, 1 / 40], termination="none",
                                                         max_ticks=20_000))),
    "equal_rates_baseline": _s(algorithm="baseline", **(_EASY | dict(rates=[1 / 40, 1 / 40],
                                                                      termination="opinion")), **_BASE),
    # rule variants
    "exposure": _s(algorithm="dmmd", **(_DIFF | dict(estimator="exposure", ci_window=60))),
    "ci_window0": _s(algorithm="dmmd", **(_EASY | dict(ci_window=0))),
    "warmup30": _s(algorithm="dmmd", **(_EASY | dict(warmup_samples=30))),
    "vote_adopt": _s(algorithm="dmmd", **(_EASY | dict(vote_adopt=True))),
    "message_loss": _s(algorithm="dmmd_sharing", **(_EASY | dict(message_loss=0.3))),
    "message_loss_dmmd": _s(algorithm="dmmd", **(_EASY | dict(message_loss=0.3))),
    "diss_opinion": _s(algorithm="dmmd", **(_EASY | dict(diss_width="opinion", ci_window=0,
                                                          termination="none", max_ticks=20_000))),
    "opinion_termination": _s(algorithm="dmmd", **(_DIFF | dict(termination="opinion"))),
    # warm-up decisive: at 5:1 rates a robot needs ~3 visits to the safe area per visit to
    # the other to get 8 samples of each, where without warm-up it would go 50:50 (the
    # tests/test_agreement.py power check: dropping warm-up moves visits_1 by ~70%)
    "warmup_rare": _s(algorithm="dmmd", **(_EASY | dict(rates=[1 / 100, 1 / 20]))),
    # hazard worlds (gammaswarm/engine/world.py, sensing.py): non-exponential gaps
    # (beta 0.5: bursty, CV 2.2; beta 2: regular, CV 0.52), rates that change (the swap
    # comes after most runs would have converged, so runs go to the horizon), imperfect
    # detection, false alarms at a quarter of the safe rate, and forgetting
    "weibull_bursty": _s(algorithm="dmmd", **(_EASY | dict(hazard="weibull", weibull_shape=0.5))),
    "weibull_regular": _s(algorithm="dmmd", **(_EASY | dict(hazard="weibull", weibull_shape=2.0))),
    "weibull_baseline": _s(algorithm="baseline", **(_EASY | dict(hazard="weibull", weibull_shape=2.0)),
                           **_BASE),
    "rate_swap": _s(algorithm="dmmd", **(_EASY | dict(rate_changes=[[6000, 1 / 25, 1 / 50]],
                                                       termination="none", max_ticks=15_000))),
    "rate_changes": _s(algorithm="baseline", **(_EASY | dict(
        rate_changes=[[2000, 1 / 25, 1 / 50], [4000, 1 / 100, 1 / 30], [7000, 1 / 50, 1 / 25]],
        termination="none", max_ticks=10_000)), **_BASE),
    "weibull_swap_forget": _s(algorithm="dmmd", **(_EASY | dict(
        hazard="weibull", weibull_shape=2.0, rate_changes=[[6000, 1 / 25, 1 / 50]], forget=0.1,
        ci_window=0, termination="none", max_ticks=15_000))),
    "detect_half": _s(algorithm="dmmd", **(_EASY | dict(detect_prob=0.5))),
    "false_alarms": _s(algorithm="dmmd_sharing", **(_EASY | dict(false_alarm_rate=1 / 200))),
    "noisy_baseline": _s(algorithm="baseline", **(_EASY | dict(detect_prob=0.7, false_alarm_rate=1 / 300)),
                         **_BASE),
    "forget": _s(algorithm="dmmd", **(_EASY | dict(forget=0.05, ci_window=0))),
    "forget_exposure": _s(algorithm="dmmd", **(_DIFF | dict(forget=0.02, estimator="exposure",
                                                             ci_window=0))),
    # second reading study (issue 10): an adopted opinion kept until own intervals
    # separate; the opinion test at its own level (0.5: below a = 3.4 the mode can lie
    # outside the interval); the baseline's timer and events rule per area
    "sticky": _s(algorithm="dmmd", **(_EASY | dict(vote_adopt=True, adopt_rule="sticky"))),
    "sticky_sharing": _s(algorithm="dmmd_sharing", **(_EASY | dict(vote_adopt=True, adopt_rule="sticky",
                                                                    separation_level=0.99))),
    "separation_level": _s(algorithm="dmmd", **(_EASY | dict(separation_level=0.5))),
    "separation_sharing": _s(algorithm="dmmd_sharing", **(_EASY | dict(separation_level=0.8,
                                                                        ci_window=0))),
    "baseline_timer": _s(algorithm="baseline", **(_EASY | dict(base_timer="per_area")), **_BASE),
    "baseline_rule": _s(algorithm="baseline", **(_EASY | dict(base_rule="per_area")), **_BASE),
    "baseline_per_area": _s(algorithm="baseline", **(_DIFF | dict(base_timer="per_area",
                                                                   base_rule="per_area")), **_BASE),
    # robots at risk (issue 9; docs/model.md, "Robots at risk"): losses by damage and by
    # breakdowns, about half the swarm within a run, on each controller and with sharing
    "damage": _s(algorithm="dmmd", **(_EASY | dict(damage_prob=0.004))),
    "damage_sharing": _s(algorithm="dmmd_sharing", **(_EASY | dict(damage_prob=0.004))),
    "damage_baseline": _s(algorithm="baseline", **(_EASY | dict(damage_prob=0.004)), **_BASE),
    "breakdowns": _s(algorithm="dmmd_sharing", **(_EASY | dict(failure_rate=5e-5))),
    "breakdowns_baseline": _s(algorithm="baseline", **(_EASY | dict(failure_rate=5e-5)), **_BASE),
    # the proposed decision rules, each registered algorithm and each switch
    "sharing_weighted_easy": _s(algorithm="dmmd_sharing_weighted", **_EASY),
    "sharing_weighted_difficult": _s(algorithm="dmmd_sharing_weighted", **_DIFF),
    "sharing_weighted_loss": _s(algorithm="dmmd_sharing_weighted", **(_EASY | dict(message_loss=0.3))),
    "info_gain_easy": _s(algorithm="dmmd_info_gain", **_EASY),
    "info_gain_three_areas": _s(algorithm="dmmd_info_gain", **(_EASY | dict(
        rates=[1 / 20, 1 / 50, 1 / 25], max_ticks=100_000))),
    "info_gain_adopt": _s(algorithm="dmmd_info_gain", **(_EASY | dict(vote_adopt=True))),
    "skip": _s(algorithm="dmmd_skip", **_EASY),
    "skip_sharing": _s(algorithm="dmmd_sharing", **(_EASY | dict(skip_margin=0.3))),
    # the exploration phase (issue 22; docs/model.md, "Exploration and feedback"): alone
    # (with the ring buffer of 30), with sharing, with 3 areas and vote_adopt, and in the
    # difficult world with sticky adoption and the rules the phase holds off (skip,
    # info_gain)
    "explore": _s(algorithm="dmmd_explore", **(_EASY | dict(explore_visits=2))),
    "explore_sharing": _s(algorithm="dmmd_sharing", **(_EASY | dict(explore_visits=2))),
    "explore_three_areas": _s(algorithm="dmmd", **(_EASY | dict(
        rates=[1 / 20, 1 / 50, 1 / 25], max_ticks=100_000, explore_visits=1, vote_adopt=True))),
    "explore_sticky_rules": _s(algorithm="dmmd", **(_DIFF | dict(
        explore_visits=4, vote_adopt=True, adopt_rule="sticky", skip_margin=0.25,
        target_rule="info_gain"))),
    # imperfect feedback (issue 22): lost measurements, measurements applied about one
    # visit cycle (~400 ticks here) or several later, on both controllers, with sharing,
    # 3 areas, vote_adopt under both adopt_rules, the full posterior and the exposure
    # estimator, and with the exploration phase
    # multi-cue areas (issue 23), two cues of weights 1 and 2: cues that agree (weighted
    # hazards 0.04 and 0.08), cues that conflict (equal unweighted totals 0.05; cue 0 favours
    # area 1, cue 1 area 0; weighted 0.06 and 0.09) with sharing and the exposure estimator
    # (every cue of a visited area updated), and the baseline's weighted counts on them
    "cues_agree": _s(algorithm="dmmd", **(_EASY_CUES | dict(cue_rates=AGREE_CUES, cue_weights=[1, 2]))),
    "cues_conflict_sharing": _s(algorithm="dmmd_sharing", **(_EASY_CUES | dict(
        cue_rates=CONFLICT_CUES, cue_weights=[1, 2], estimator="exposure"))),
    "cues_baseline": _s(algorithm="baseline", **(_EASY_CUES | dict(cue_rates=CONFLICT_CUES,
                                                                   cue_weights=[1, 2])), **_BASE),
    "feedback_lost": _s(algorithm="dmmd", **(_EASY | dict(feedback_prob=0.6))),
    "feedback_delay": _s(algorithm="dmmd", **(_EASY | dict(feedback_delay=400))),
    # (delay 40: due at the end of a nest stay or of a skip about half the time)
    "feedback_sharing": _s(algorithm="dmmd_sharing", **(_EASY | dict(feedback_prob=0.7,
                                                                      feedback_delay=40,
                                                                      skip_margin=0.3))),
    "feedback_three_areas": _s(algorithm="dmmd", **(_EASY | dict(
        rates=[1 / 20, 1 / 50, 1 / 25], max_ticks=100_000, feedback_prob=0.8, feedback_delay=500,
        vote_adopt=True, explore_visits=1))),
    "feedback_sticky": _s(algorithm="dmmd", **(_DIFF | dict(
        feedback_prob=0.75, feedback_delay=1500, vote_adopt=True, adopt_rule="sticky",
        ci_window=0))),
    "feedback_exposure": _s(algorithm="dmmd", **(_DIFF | dict(
        estimator="exposure", ci_window=60, feedback_delay=800))),
    "feedback_baseline": _s(algorithm="baseline", **(_EASY | dict(feedback_prob=0.6,
                                                                   feedback_delay=300)), **_BASE),
    # paths (issue 23): a diamond, two layers of two segments (a safe and a risky one each),
    # four paths of two segments; the correct path [0, 2] has hazard 0.02 against 0.05,
    # 0.05 and 0.08 (twin: ~27 ms per rep, every run of 8 ends by consensus, all correct)
    "paths_diamond": _s(algorithm="dmmd", **(_EASY | dict(
        rates=[1 / 100, 1 / 25, 1 / 100, 1 / 25], paths=[[0, 2], [0, 3], [1, 2], [1, 3]]))),
    "paths_baseline": _s(algorithm="baseline", **(_EASY | dict(
        rates=[1 / 100, 1 / 25, 1 / 100, 1 / 25], paths=[[0, 2], [0, 3], [1, 2], [1, 3]])), **_BASE),
}
