"""plan.plan_passes, rule by rule, without images: which passes a first pass's outcome asks for."""
import numpy as np
import pytest

from qrreader.options import ReaderOptions
from qrreader.passes import PassOutcome, Spot, outcome_of
from qrreader.plan import LOCAL_CAP, RULES, plan_passes, replace_table

VGA, HD, THUMB = (480, 640), (1080, 1920), (300, 400)
MID = (600, 800)   # not small (0.48 Mpx), too small for the scaled-down pass: the rules of a medium frame
LIKE = Spot(100.0, 100.0, 3.0, True)   # over plan.TINY_MODULE: no pass at twice the size around it
UNLIKE = Spot(500.0, 300.0, 4.0, False)


def reasons(plan):
    return [p.reason for p in plan]


def test_nothing_found_in_a_large_frame_gives_quarter_offset_scaled_down_narrow_window_light_on_dark_and_sharpened():
    plan = plan_passes(PassOutcome(), [], HD, 89, ReaderOptions())
    assert reasons(plan) == ["quarter offset (nothing found)", "scaled down (nothing read)",
                             "narrow window (nothing read)", "light-on-dark offset", "sharpened (nothing read)"]
    assert (plan[0].scale, plan[0].window, plan[0].C, plan[0].region) == (1, 89, 2, None)   # C // 4
    assert plan[1].if_nothing_read and plan[1].scale == 2 and plan[1].window == 91 and plan[1].region is None
    # bench/hardcases.py contrast bins at 1920x1080: clutter in an 89 px window outweighs 20-30 grey levels
    assert (plan[2].if_nothing_read, plan[2].scale, plan[2].window, plan[2].C, plan[2].region) == (True, 1, 41, 5, None)


def test_the_narrow_window_pass_only_where_the_automatic_window_is_over_61_px():
    assert "narrow window (nothing read)" in reasons(plan_passes(PassOutcome(), [], (800, 1000), 67, ReaderOptions()))
    assert "narrow window (nothing read)" not in reasons(plan_passes(PassOutcome(), [], (720, 1280), 61,
                                                                     ReaderOptions()))
    assert "narrow window (nothing read)" not in reasons(plan_passes(PassOutcome(), [], HD, 89,
                                                                     ReaderOptions(narrow_when_empty=False)))
    assert "narrow window (nothing read)" not in reasons(plan_passes(PassOutcome(), [], HD, 89,
                                                                     ReaderOptions.preset("balanced")))


def test_a_vga_frame_with_nothing_found_gets_the_quarter_offset_and_the_light_on_dark_pass():
    assert reasons(plan_passes(PassOutcome(), [], MID, 41, ReaderOptions())) == ["quarter offset (nothing found)",
                                                                                 "light-on-dark offset",
                                                                                 "sharpened (nothing read)"]
    assert reasons(plan_passes(PassOutcome(), [], MID, 41, ReaderOptions(faint_when_empty=False))) == [
        "light-on-dark offset", "sharpened (nothing read)"]
    assert plan_passes(PassOutcome(), [], MID, 41, ReaderOptions(faint_when_empty=False, light_on_dark=False,
                                                                 sharpened_frame=False)) == []


def test_a_frame_that_read_a_code_and_left_nothing_gets_no_more_passes():
    assert plan_passes(PassOutcome(), [4.0], MID, 41, ReaderOptions()) == []


def test_left_overs_that_look_like_finders_and_want_another_window_get_a_fitted_window_and_half_offset():
    out = PassOutcome(1, 121, (LIKE,), 121)
    plan = plan_passes(out, [], MID, 41, ReaderOptions())
    assert reasons(plan) == ["window fitted to left-overs", "half offset (faint codes)", "sharpened (nothing read)"]
    assert (plan[0].scale, plan[0].window, plan[0].C) == (1, 121, 10)
    assert (plan[1].window, plan[1].C) == (41, 5)
    assert plan[0].region is not None and plan[0].region == plan[1].region    # around the left-over only


def test_a_fitted_window_above_the_largest_is_taken_on_a_scaled_down_frame_without_regions():
    plan = plan_passes(PassOutcome(1, 400, (LIKE,), 400), [], HD, 89, ReaderOptions())
    assert (plan[0].scale, plan[0].window, plan[0].region) == (2, 201, None)


def test_left_overs_like_no_finder_get_no_fitted_window():
    plan = plan_passes(PassOutcome(1, 121, (UNLIKE,), 121), [], MID, 41, ReaderOptions())
    assert reasons(plan) == ["half offset (faint codes)", "light-on-dark offset", "sharpened (nothing read)"]


def test_a_frame_that_read_codes_takes_left_overs_like_no_finder_for_texture():
    assert plan_passes(PassOutcome(1, 121, (UNLIKE,), 121), [4.0], MID, 41, ReaderOptions()) == []


def test_a_small_offset_c_is_not_halved():
    plan = plan_passes(PassOutcome(1, None, (LIKE,), 41), [], MID, 41, ReaderOptions(C=3))
    assert reasons(plan) == ["sharpened (nothing read)"]


def test_a_small_frame_that_read_a_code_gets_a_window_fitted_to_its_module_and_twice_the_size():
    plan = plan_passes(PassOutcome(), [3.0], THUMB, 33, ReaderOptions())
    assert reasons(plan) == ["window fitted to codes read", "twice the size (small frame)"]
    assert plan[0].window == 19 and (plan[1].scale, plan[1].window) == (0.5, 67)


def test_a_code_fitted_window_close_to_the_automatic_one_is_not_run():
    plan = plan_passes(PassOutcome(), [5.0], THUMB, 33, ReaderOptions())
    assert reasons(plan) == ["twice the size (small frame)"]


def test_small_frames_run_three_extra_passes_at_most_others_two():
    out = PassOutcome(2, 121, (LIKE, UNLIKE), 121)
    assert len(plan_passes(out, [], THUMB, 33, ReaderOptions(sharpened_frame=False))) == 3
    assert reasons(plan_passes(out, [], MID, 41, ReaderOptions(sharpened_frame=False))) == [
        "window fitted to left-overs", "half offset (faint codes)"]


def test_a_given_window_turns_the_fitted_and_size_passes_off():
    plan = plan_passes(PassOutcome(1, 121, (LIKE,), 121), [3.0], THUMB, 33, ReaderOptions(window=33))
    assert reasons(plan) == ["half offset (faint codes)", "sharpened (finder-like left-overs)"]
    plan = plan_passes(PassOutcome(), [], HD, 33, ReaderOptions(window=33))
    assert reasons(plan) == ["quarter offset (nothing found)", "light-on-dark offset", "sharpened (nothing read)"]
    assert plan[1].window == 33


def test_options_switch_rules_off():
    out = PassOutcome(1, 121, (LIKE,), 121)
    assert plan_passes(out, [], MID, 41, ReaderOptions(extra_passes=False, fitted_window=False,
                                                       sharpened_frame=False)) == []
    assert plan_passes(PassOutcome(), [], HD, 89, ReaderOptions(downscale_when_empty=False, faint_when_empty=False,
                                                                light_on_dark=False, narrow_when_empty=False,
                                                                sharpened_frame=False)) == []
    assert len(plan_passes(PassOutcome(), [3.0], THUMB, 33, ReaderOptions(small_frame_pixels=0))) == 0


def test_outcome_wants_a_window_only_when_the_left_overs_module_does_not_suit_this_one():
    spots = [Spot(10.0, 10.0, 20.0, True)]
    assert outcome_of(spots, np.array([20.0]), np.array([30]), 41, 1).want == 121
    assert outcome_of([Spot(10.0, 10.0, 6.0, True)], np.array([6.0]), np.array([30]), 41, 1).want is None
    assert outcome_of([Spot(1.0, 1.0, 1.0, False)] * 41, np.ones(41), np.ones(41), 41, 1) == PassOutcome()


def test_the_first_pass_is_scaled_down_by_a_whole_factor_to_at_most_first_pass_pixels():
    from qrreader.passes import first_pass
    assert (first_pass(HD, ReaderOptions()).scale, first_pass(HD, ReaderOptions()).window) == (1, 91)
    p = first_pass(HD, ReaderOptions(first_pass_pixels=600_000))
    assert (p.scale, p.window, p.reason) == (2, 45, "first, 2x smaller")
    assert first_pass(MID, ReaderOptions(first_pass_pixels=600_000)).scale == 1
    # the scaled-down pass for frames without a code is not run again at the first pass's scale
    assert "scaled down (nothing read)" not in reasons(plan_passes(PassOutcome(), [], HD, 91, ReaderOptions(), 2))


INVERTED = Spot(300.0, 200.0, 2.0, False, 1)


def test_the_light_on_dark_pass_is_the_frame_at_minus_twice_the_offset_for_light_on_dark_patterns_only():
    # test_light_on_dark.py: a 2 px light-on-dark code that C=10 hides and C=-20 reads
    plan = plan_passes(PassOutcome(), [], MID, 41, ReaderOptions())
    p = plan[-2]
    assert (p.reason, p.scale, p.window, p.C, p.pol, p.region) == ("light-on-dark offset", 1, 51, -20, 1, None)  # auto: 600 / 12
    assert plan_passes(PassOutcome(), [], MID, 41, ReaderOptions(C=7))[-2].C == -14
    assert all(q.pol is None for q in plan if q is not p)
    # at the first pass's scale and window (a scaled-down first pass gets no sharpened one)
    p = plan_passes(PassOutcome(), [], HD, 91, ReaderOptions(first_pass_pixels=600_000), 2)[-1]
    assert (p.reason, p.scale, p.window) == ("light-on-dark offset", 2, 45)


def test_a_normal_finder_left_over_in_a_frame_that_read_nothing_asks_for_no_light_on_dark_pass():
    assert "light-on-dark offset" in reasons(plan_passes(PassOutcome(1, None, (INVERTED,), 15), [], MID, 41,
                                                         ReaderOptions()))
    assert "light-on-dark offset" not in reasons(plan_passes(PassOutcome(1, None, (LIKE,), 15), [], MID, 41,
                                                             ReaderOptions()))
    assert "light-on-dark offset" not in reasons(plan_passes(PassOutcome(2, None, (INVERTED, LIKE), 15), [], MID,
                                                             41, ReaderOptions()))


def test_a_frame_that_read_codes_gets_the_light_on_dark_pass_only_when_one_is_light_on_dark_and_some_are_left():
    out = PassOutcome(1, None, (UNLIKE,), 15)
    assert "light-on-dark offset" in reasons(plan_passes(out, [2.0], MID, 41, ReaderOptions(), 1, True))
    assert "light-on-dark offset" not in reasons(plan_passes(out, [2.0], MID, 41, ReaderOptions(), 1, False))
    assert "light-on-dark offset" not in reasons(plan_passes(PassOutcome(), [2.0], MID, 41, ReaderOptions(), 1, True))


def test_no_light_on_dark_pass_without_a_positive_offset_or_when_switched_off():
    for o in (ReaderOptions(C=0), ReaderOptions(C=-5), ReaderOptions(light_on_dark=False)):
        assert "light-on-dark offset" not in reasons(plan_passes(PassOutcome(), [], MID, 41, o))


PAIR = (Spot(615.0, 336.0, 7.4, True), Spot(669.0, 247.0, 6.4, True))   # many/image002: two finders, the third lost


def test_two_finder_like_left_overs_in_a_frame_that_read_nothing_get_a_negative_offset_pass_around_them():
    out = PassOutcome(2, None, PAIR, 45)
    for shape in (MID, HD):
        plan = plan_passes(out, [], shape, 49, ReaderOptions())
        third = [p for p in plan if p.reason == "negative offset (a lost third finder)"]
        assert len(third) == 1 and (third[0].C, third[0].pol, third[0].window, third[0].scale) == (-10, 0, 49, 1)
    assert plan_passes(out, [], MID, 49, ReaderOptions())[-1].region is None     # 60 modules: the whole MID frame
    (x0, y0, x1, y1), = third[0].region                                          # a box of the HD frame
    assert (x1 - x0) * (y1 - y0) < 0.75 * HD[0] * HD[1]
    assert all(x0 + 60 * 6 <= s.x < x1 - 60 * 6 and y0 <= s.y < y1 for s in PAIR)


def test_no_lost_third_pass_after_a_read_code_for_one_pattern_for_mixed_polarities_or_when_switched_off():
    name = "negative offset (a lost third finder)"
    assert name not in reasons(plan_passes(PassOutcome(2, None, PAIR, 45), [4.0], MID, 49, ReaderOptions()))
    assert name not in reasons(plan_passes(PassOutcome(1, None, PAIR[:1], 45), [], MID, 49, ReaderOptions()))
    mixed = (PAIR[0], PAIR[1]._replace(pol=1))
    assert name not in reasons(plan_passes(PassOutcome(2, None, mixed, 45), [], MID, 49, ReaderOptions()))
    unlike = tuple(s._replace(finder_like=False) for s in PAIR)
    assert name not in reasons(plan_passes(PassOutcome(2, None, unlike, 45), [], MID, 49, ReaderOptions()))
    assert name not in reasons(plan_passes(PassOutcome(2, None, PAIR, 45), [], MID, 49,
                                           ReaderOptions(lost_third=False)))
    assert name not in reasons(plan_passes(PassOutcome(2, None, PAIR, 45), [], MID, 49,
                                           ReaderOptions.preset("balanced")))


def test_a_vga_frame_is_small_in_thorough_but_not_in_balanced():
    # bench/hardcases.py (640x480): +34 codes with the pass at twice the size (docs/tuning.md); balanced, the
    # node's default, keeps VGA out of it (the pass's transient arrays cost the node ~70 MiB at VGA)
    out = PassOutcome(1, None, (LIKE,), 41)
    assert "twice the size (small frame)" in reasons(plan_passes(out, [], VGA, 41, ReaderOptions()))
    assert "twice the size (small frame)" not in reasons(plan_passes(out, [], VGA, 41, ReaderOptions.preset("balanced")))
    assert "twice the size (small frame)" not in reasons(plan_passes(out, [], MID, 41, ReaderOptions()))


def test_fast_reads_a_large_frame_that_read_nothing_scaled_down_and_nothing_else():
    # the BoofCV dev half at 1080p: fast 451 -> 461 codes (docs/tuning.md); close-up codes of 30 px modules
    assert reasons(plan_passes(PassOutcome(), [], HD, 89, ReaderOptions.preset("fast"))) == ["scaled down (nothing read)"]
    assert plan_passes(PassOutcome(), [], MID, 51, ReaderOptions.preset("fast")) == []


def test_fast_caps_the_automatic_window_at_61_px():
    # the BoofCV dev half fitted to 1080p: fast 464 -> 485 codes with the 91 px window capped (docs/tuning.md)
    assert ReaderOptions.preset("fast").auto_window(1080, 1920) == 61
    assert ReaderOptions().auto_window(1080, 1920) == 91
    assert ReaderOptions.preset("fast").auto_window(480, 640) == 41
    assert ReaderOptions.preset("fast", window=101).auto_window(1080, 1920) == 101   # a given window is kept


def test_tiny_finder_like_left_overs_in_a_large_frame_get_the_pass_at_twice_the_size_around_them():
    # the BoofCV dev half's sheets of codes fitted to 1080p (lots: 220 -> 240 of 240 codes, docs/tuning.md)
    tiny = Spot(600.0, 500.0, 2.0, True)
    plan = plan_passes(PassOutcome(1, None, (tiny,), 15), [3.0], HD, 89, ReaderOptions())
    (p,) = [p for p in plan if p.reason == "twice the size (tiny modules)"]
    assert p.scale == 0.5 and p.window == 31 and len(p.region) == 1
    x0, y0, x1, y1 = p.region[0]                 # enlarged px: around (1200, 1000), 120 modules of 4 px
    assert x0 <= 1200 - 480 and x1 >= 1200 + 480 and y0 <= 1000 - 480 and y1 >= 1000 + 480
    assert all(v % 2 == 0 for v in p.region[0])
    # not for modules over 2.5 px, patterns like no finder, small frames (their pass is the whole frame) or fast
    for out, shape, opts in ((PassOutcome(1, None, (Spot(600.0, 500.0, 3.0, True),), 19), HD, ReaderOptions()),
                             (PassOutcome(1, None, (Spot(600.0, 500.0, 2.0, False),), 15), HD, ReaderOptions()),
                             (PassOutcome(1, None, (tiny,), 15), VGA, ReaderOptions()),
                             (PassOutcome(1, None, (tiny,), 15), HD, ReaderOptions.preset("fast")),
                             (PassOutcome(1, None, (tiny,), 15), HD, ReaderOptions(tiny_twice=False))):
        assert "twice the size (tiny modules)" not in reasons(plan_passes(out, [3.0], shape, 89, opts))


def test_the_sharpened_pass_is_last_whole_frame_when_nothing_was_read_else_around_finder_like_left_overs():
    # bench/hardcases.py blur bins at 1920x1080 (docs/tuning.md): blur rounds the finders' rings away from 1:1:3:1:1
    p = plan_passes(PassOutcome(), [], HD, 89, ReaderOptions())[-1]
    assert (p.reason, p.sharpen, p.if_nothing_read, p.region, p.scale, p.window, p.C) == (
        "sharpened (nothing read)", True, True, None, 1, 89, 10)
    p = plan_passes(PassOutcome(1, None, (LIKE,), 41), [3.0], HD, 89, ReaderOptions())[-1]
    assert (p.reason, p.sharpen, p.if_nothing_read) == ("sharpened (finder-like left-overs)", True, False)
    assert p.region is not None
    assert not any(q.sharpen for q in plan_passes(PassOutcome(1, None, (UNLIKE,), 41), [3.0], HD, 89, ReaderOptions()))
    assert not any(q.sharpen for q in plan_passes(PassOutcome(), [], HD, 89, ReaderOptions.preset("balanced")))


def test_after_the_sharpened_and_light_on_dark_passes_their_finder_like_left_overs_get_the_window_that_suits_them():
    from qrreader.passes import fitted_again
    sharp = plan_passes(PassOutcome(), [], HD, 89, ReaderOptions())[-1]
    p = fitted_again(sharp, PassOutcome(1, 21, (LIKE,), 21), HD, ReaderOptions())
    assert (p.reason, p.sharpen, p.window, p.C, p.pol) == ("sharpened, window fitted to left-overs", True, 21, 10, None)
    assert p.region is not None
    lod = plan_passes(PassOutcome(), [], HD, 89, ReaderOptions())[-2]
    p = fitted_again(lod, PassOutcome(1, 15, (LIKE,), 15), HD, ReaderOptions())
    assert (p.reason, p.sharpen, p.window, p.C, p.pol) == ("light-on-dark, window fitted to left-overs", False, 15, -20, 1)
    assert fitted_again(sharp, PassOutcome(1, None, (LIKE,), 89), HD, ReaderOptions()) is None    # the window suits
    assert fitted_again(sharp, PassOutcome(1, 21, (UNLIKE,), 21), HD, ReaderOptions()) is None
    assert fitted_again(sharp, PassOutcome(1, 21, (LIKE,), 21), HD, ReaderOptions(window=41)) is None
    assert fitted_again(sharp, None, HD, ReaderOptions()) is None
    first = plan_passes(PassOutcome(), [], HD, 89, ReaderOptions())[0]       # a pass that does not ask for one
    assert fitted_again(first, PassOutcome(1, 21, (LIKE,), 21), HD, ReaderOptions()) is None


def test_photos_larger_than_four_megapixels_get_no_sharpened_pass():
    assert not any(q.sharpen for q in plan_passes(PassOutcome(), [], (3024, 4032), 252, ReaderOptions()))


FAST = ReaderOptions.preset("fast")


def after_a_code(outcome, read_modules):
    """fast's plan at 1080p after a first pass at half the size that read codes (the passes it runs)."""
    return [p for p in plan_passes(outcome, read_modules, HD, 61, FAST, first_scale=2) if not p.if_nothing_read]


def test_after_a_scaled_down_first_pass_that_read_nothing_the_whole_frame_at_full_size_comes_first():
    """fast at 1080p: modules under ~3 px are lost at half size (curved/image029, fitted to 1080p)."""
    plan = plan_passes(PassOutcome(), [], HD, 61, FAST, first_scale=2)
    assert reasons(plan) == ["full size (nothing read scaled down)", "scaled down (nothing read)"]
    assert (plan[0].scale, plan[0].window, plan[0].region) == (1, 61, None)
    # the scaled-down pass runs though the first pass had its scale: its window is twice as wide (close/image009)
    assert (plan[1].scale, plan[1].window) == (2, 91)


def test_after_a_scaled_down_first_pass_that_read_small_codes_the_whole_frame_at_full_size():
    """A sheet of codes at native size (lots/image005): a few read at a quarter of the size, the rest unseen."""
    assert reasons(after_a_code(PassOutcome(), [5.0])) == ["full size (small codes read scaled down)"]


def test_after_a_scaled_down_first_pass_that_read_large_codes_only_its_small_or_finder_like_left_overs():
    assert after_a_code(PassOutcome(), [8.0]) == []
    small = Spot(900.0, 500.0, 3.5, False)
    plan = after_a_code(outcome_of([small], np.array([1.75]), np.array([20]), 45, 2), [8.0])
    assert reasons(plan) == ["full size (left-overs)"]
    assert plan[0].scale == 1 and plan[0].region is not None
    big = Spot(900.0, 500.0, 9.0, False)
    assert after_a_code(outcome_of([big], np.array([4.5]), np.array([20]), 45, 2), [8.0]) == []


def test_no_full_size_pass_after_a_first_pass_at_full_size():
    assert reasons(plan_passes(PassOutcome(), [], HD, 61, FAST)) == ["scaled down (nothing read)"]
    assert reasons(plan_passes(PassOutcome(), [5.0], HD, 61, FAST)) == ["scaled down (nothing read)"]


def test_a_frame_with_bright_marks_gets_them_clipped_last_whatever_was_read():
    plan = plan_passes(PassOutcome(), [4.0], MID, 41, ReaderOptions(), clip=90)
    assert reasons(plan) == ["bright marks clipped"]
    assert (plan[0].clip, plan[0].region, plan[0].if_nothing_read) == (90, None, False)
    assert reasons(plan_passes(PassOutcome(), [], MID, 41, ReaderOptions(), clip=90))[-2:] == [
        "sharpened (nothing read)", "bright marks clipped"]
    assert plan_passes(PassOutcome(), [4.0], MID, 41, ReaderOptions()) == []
    assert plan_passes(PassOutcome(), [4.0], MID, 41, ReaderOptions.preset("balanced"), clip=90) == []


def test_the_bright_marks_pass_thresholds_at_the_narrow_window():
    # a dim code beside the marks wants its own neighbourhood's mean, not the lit frame's (bright_spots/image015)
    for shape, window, want in (((3024, 4032), 253, 115), (HD, 91, 41), ((480, 640), 41, 41)):
        plan = plan_passes(PassOutcome(), [9.0], shape, window, ReaderOptions(), clip=120)
        assert [p.window for p in plan if p.reason == "bright marks clipped"] == [want]


def test_the_narrow_window_is_41_px_up_to_1080p_and_grows_with_the_automatic_one_above():
    narrow = [p for p in plan_passes(PassOutcome(), [], (2160, 3840), 181, ReaderOptions())
              if p.reason == "narrow window (nothing read)"]
    assert narrow[0].window == 81
    narrow = [p for p in plan_passes(PassOutcome(), [], HD, 91, ReaderOptions()) if p.reason.startswith("narrow")]
    assert narrow[0].window == 41


def test_fast_keeps_the_fitted_window_of_finder_like_left_overs_and_no_other_extra_pass():
    # fast at VGA read 303 -> 343 of the dev half's 680 codes with it (nominal/image033: a 15 px window)
    fast = ReaderOptions.preset("fast")
    plan = plan_passes(PassOutcome(1, 121, (LIKE,), 121), [], VGA, 41, fast)
    assert reasons(plan) == ["window fitted to left-overs"]
    assert plan_passes(PassOutcome(1, 121, (UNLIKE,), 121), [], VGA, 41, fast) == []
    assert plan_passes(PassOutcome(1, 121, (LIKE,), 121), [], VGA, 41, fast.replace(fitted_window=False)) == []
    # and its own switch at every level
    plan = plan_passes(PassOutcome(1, 121, (LIKE,), 121), [], MID, 41, ReaderOptions(fitted_window=False))
    assert reasons(plan) == ["half offset (faint codes)", "sharpened (nothing read)"]


def test_no_fitted_window_near_the_window_of_the_full_size_pass_after_a_scaled_down_first_one():
    # bench.ab's 4K frame of 5 codes (fast): the full-size pass at 61 px, then 55 px again, took 30 -> 63 ms
    fast = ReaderOptions.preset("fast")
    plan = reasons(plan_passes(PassOutcome(1, 55, (LIKE,), 55), [], HD, 61, fast, first_scale=2))
    assert plan[0] == "full size (nothing read scaled down)" and "window fitted to left-overs" not in plan
    plan = reasons(plan_passes(PassOutcome(1, 15, (LIKE,), 15), [], HD, 61, fast, first_scale=2))
    assert plan[:2] == ["full size (nothing read scaled down)", "window fitted to left-overs"]


# one outcome each rule fires on: (outcome, read_modules, shape, window, options, first_scale, read_inverted, clip)
FIRES = {
    "full size": (PassOutcome(), [], HD, 61, FAST, 2, False, None),
    "window fitted to left-overs": (PassOutcome(1, 121, (LIKE,), 121), [], MID, 41, ReaderOptions(), 1, False, None),
    "window fitted to codes read": (PassOutcome(), [3.0], THUMB, 33, ReaderOptions(), 1, False, None),
    "half offset (faint codes)": (PassOutcome(1, None, (LIKE,), 41), [], MID, 41, ReaderOptions(), 1, False, None),
    "twice the size (small frame)": (PassOutcome(1, None, (LIKE,), 41), [], VGA, 41, ReaderOptions(), 1, False, None),
    "quarter offset (nothing found)": (PassOutcome(), [], MID, 41, ReaderOptions(), 1, False, None),
    "twice the size (tiny modules)": (PassOutcome(1, None, (Spot(600.0, 500.0, 2.0, True),), 15), [3.0], HD, 89,
                                      ReaderOptions(), 1, False, None),
    "scaled down (nothing read)": (PassOutcome(), [], HD, 89, ReaderOptions(), 1, False, None),
    "narrow window (nothing read)": (PassOutcome(), [], HD, 89, ReaderOptions(), 1, False, None),
    "light-on-dark offset": (PassOutcome(), [], MID, 41, ReaderOptions(), 1, False, None),
    "negative offset (a lost third finder)": (PassOutcome(2, None, PAIR, 45), [], MID, 49, ReaderOptions(), 1,
                                              False, None),
    "sharpened": (PassOutcome(), [], HD, 89, ReaderOptions(), 1, False, None),
    "bright marks clipped": (PassOutcome(), [4.0], MID, 41, ReaderOptions(), 1, False, 90),
}


@pytest.mark.parametrize("rule", RULES, ids=[r.name for r in RULES])
def test_each_rule_makes_its_pass_and_each_of_its_switches_turns_it_off(rule):
    outcome, read, shape, window, options, scale, inverted, clip = FIRES[rule.name]

    def made(o):
        return [p for p in plan_passes(outcome, read, shape, window, o, scale, inverted, clip)
                if p.reason.startswith(rule.name)]

    assert len(made(options)) == 1
    for name in rule.switches:
        assert made(options.replace(**{name: False})) == []
    assert all(isinstance(getattr(ReaderOptions(), name), bool) for name in rule.switches)


def test_the_rules_run_in_their_table_order_and_the_local_ones_are_capped():
    # a frame that asks for every local pass: the first LOCAL_CAP of them in RULES order, around the left-overs
    out = PassOutcome(2, 121, (LIKE, UNLIKE), 121)
    local = [r.name for r in RULES if r.local]
    assert reasons(plan_passes(out, [], MID, 41, ReaderOptions(sharpened_frame=False))) == \
        [n for n in local if n != "window fitted to codes read"][:LOCAL_CAP]
    order = {r.name: k for k, r in enumerate(RULES)}
    plan = plan_passes(PassOutcome(), [], HD, 89, ReaderOptions())
    ranks = [next(order[n] for n in order if p.reason.startswith(n)) for p in plan]
    assert ranks == sorted(ranks) and len(plan) == 5


def test_the_pass_table_in_docs_is_the_rule_table():
    """docs/pipeline.md's table is made from RULES (python tools/pass_table.py --write), and each rule's
    docs/tuning.md anchor is a heading there."""
    import re
    from pathlib import Path

    docs = Path(__file__).resolve().parents[2] / "docs"
    assert replace_table((docs / "pipeline.md").read_text()) == (docs / "pipeline.md").read_text()
    slugs = {re.sub(r"[^\w\- ]", "", h.strip().lower()).replace(" ", "-")
             for h in re.findall(r"^#+ (.*)$", (docs / "tuning.md").read_text(), re.M)}
    assert {r.tuning for r in RULES} <= slugs
