#!/usr/bin/env python3
"""Writes the small sample recordings in this folder (run it here; the output is committed).

Each file imitates what the tracker's own software exports (column names, units, missing-value
conventions, event rows) with a short, hand-countable pattern of invalid samples. README.md
lists the counts the tests assert."""
import math


def eye_path(k, n, start=(960.0, 540.0), end=(1400.0, 300.0)):
    """A fixation, a saccade in the middle third of the first half, a fixation."""
    f = min(1.0, max(0.0, (k - 0.45 * n) / (0.05 * n)))
    s = f * f * f * (10 - 15 * f + 6 * f * f)
    jitter = 0.6 * math.sin(k * 1.7)
    return (start[0] + s * (end[0] - start[0]) + jitter, start[1] + s * (end[1] - start[1]) - jitter)


def tobii_pro_lab():
    # Tobii Pro Spectrum at 1200 Hz exported by Pro Lab with microsecond timestamps. Mouse rows
    # and event rows are interleaved and are not gaze samples.
    cols = ["Recording timestamp [\u03bcs]", "Computer timestamp [\u03bcs]", "Sensor", "Participant name",
            "Recording name", "Recording resolution height", "Recording resolution width",
            "Eye movement type", "Gaze point X [DACS px]", "Gaze point Y [DACS px]",
            "Gaze point left X [DACS px]", "Gaze point left Y [DACS px]",
            "Gaze point right X [DACS px]", "Gaze point right Y [DACS px]",
            "Pupil diameter left [mm]", "Pupil diameter right [mm]", "Validity left", "Validity right", "Event"]
    rows = ["\t".join(cols)]
    n = 240
    t0 = 1051981650
    blink = set(range(150, 162))          # 12 samples: both eyes invalid, no gaze point
    one_eye = {40, 41, 42, 90, 91, 200}   # 6 samples: left eye lost, still a gaze point
    for k in range(n):
        t = t0 + (k * 2500) // 3            # 833/834 us steps: 1200 Hz
        if k == 0:
            rows.append("\t".join([str(t), str(t + 5), "", "P01", "Recording1", "1080", "1920"] + [""] * 11 + ["RecordingStart"]))
        if k in (30, 120, 210):
            rows.append("\t".join([str(t + 100), str(t + 105), "Mouse", "P01", "Recording1", "1080", "1920"] + [""] * 12))
        x, y = eye_path(k, n)
        mv = "Saccade" if 0.45 * n <= k <= 0.5 * n else "Fixation"
        if k in blink:
            vals = ["", "", "", "", "", "", "", "", "Invalid", "Invalid"]
            mv = "EyesNotFound"
        elif k in one_eye:
            vals = [f"{x:.0f}", f"{y:.0f}", "", "", f"{x + 3:.0f}", f"{y - 2:.0f}", "", "3.412", "Invalid", "Valid"]
        else:
            vals = [f"{x:.0f}", f"{y:.0f}", f"{x - 3:.0f}", f"{y + 2:.0f}", f"{x + 3:.0f}", f"{y - 2:.0f}",
                    "3.398", "3.412", "Valid", "Valid"]
        rows.append("\t".join([str(t), str(t + 5), "Eye Tracker", "P01", "Recording1", "1080", "1920", mv] + vals + [""]))
    open("tobii_pro_lab.tsv", "w", newline="\r\n").write("\n".join(rows) + "\n")


def tobii_studio():
    # Tobii T60 XL (60 Hz) exported by Tobii Studio: millisecond timestamps, per-eye positions,
    # validity codes 0..4 and -1 for missing values.
    cols = ["Timestamp", "Number", "LGazePos2dx", "LGazePos2dy", "LDist", "LPupil", "LValidity",
            "RGazePos2dx", "RGazePos2dy", "RDist", "RPupil", "RValidity"]
    rows = ["\t".join(cols)]
    n = 120
    blink = set(range(60, 69))          # 9 rows: both eyes code 4, positions -1
    one_eye = {10, 11, 12, 100, 101}    # 5 rows: right eye code 4 -> left eye only, valid
    unsure = {30, 31, 32}               # 3 rows: both eyes code 2 -> invalid, positions kept
    for k in range(n):
        t = 2353 + round(k * 1000 / 60)
        x, y = eye_path(k, n, (700, 500), (1100, 650))
        if k in blink:
            l = r = ["-1", "-1", "-1", "-1", "4"]
        elif k in one_eye:
            l = [f"{x:.1f}", f"{y:.1f}", "612.4", "3.21", "0"]
            r = ["-1", "-1", "-1", "-1", "4"]
        elif k in unsure:
            l = [f"{x:.1f}", f"{y:.1f}", "612.4", "3.21", "2"]
            r = [f"{x + 4:.1f}", f"{y:.1f}", "610.9", "3.30", "2"]
        else:
            l = [f"{x - 2:.1f}", f"{y:.1f}", "612.4", "3.21", "0"]
            r = [f"{x + 2:.1f}", f"{y:.1f}", "610.9", "3.30", "0"]
        rows.append("\t".join([str(t), str(k)] + l + r))
    open("tobii_studio.tsv", "w").write("\n".join(rows) + "\n")


PREAMBLE = """** CONVERTED FROM D:\\data\\{name}.edf using edfapi 4.2.1 Jan 19 2021 on Wed Mar  3 10:14:21 2021
** DATE: Wed Mar  3 10:02:11 2021
** TYPE: EDF_FILE BINARY EVENT SAMPLE TAGGED
** VERSION: EYELINK II 1
** SOURCE: EYELINK CL
** EYELINK II CL v6.12 Feb  1 2018 (EyeLink Portable Duo)
** CAMERA: EyeLink USBCAM Version 1.01
** SERIAL NUMBER: CLU-DAB50
** CAMERA_CONFIG: DAB50200.SCD
** RECORDED BY gazecast sample
** SREB2.2.299 WIN32 LID:20A87A96 Mod:2021.01.19 10:20 MEZ
**
"""


def eyelink_mono():
    # EyeLink 1000 Plus, left eye, 1000 Hz, one block; a blink writes '.' for the position.
    out = [PREAMBLE.format(name="mono").rstrip("\n")]
    t0 = 2252663
    out += [f"MSG\t{t0 - 9} DISPLAY_COORDS 0 0 1919 1079",
            f"MSG\t{t0 - 8} RECCFG CR 1000 2 1 L",
            f"MSG\t{t0 - 8} ELCLCFG BTABLER",
            f"MSG\t{t0 - 8} GAZE_COORDS 0.00 0.00 1919.00 1079.00",
            f"MSG\t{t0 - 8} THRESHOLDS L 92 226",
            f"START\t{t0} \tLEFT\tSAMPLES\tEVENTS",
            "PRESCALER\t1", "VPRESCALER\t1", "PUPIL\tAREA",
            "EVENTS\tGAZE\tLEFT\tRATE\t1000.00\tTRACKING\tCR\tFILTER\t2",
            "SAMPLES\tGAZE\tLEFT\tRATE\t1000.00\tTRACKING\tCR\tFILTER\t2",
            f"SFIX L   {t0}"]
    n = 300
    blink = range(200, 220)  # 20 samples
    for k in range(n):
        t = t0 + k
        if k == 130:
            out.append(f"EFIX L   {t0}\t{t - 1}\t{130}\t  961.0\t  541.1\t   1207")
            out.append(f"SSACC L  {t}")
        if k == 146:
            out.append(f"ESACC L  {t0 + 130}\t{t - 1}\t16\t  961.0\t  541.2\t 1399.5\t  300.4\t  11.02\t    512")
            out.append(f"SFIX L   {t}")
        if k == 199:
            out.append(f"EFIX L   {t0 + 146}\t{t}\t54\t 1400.1\t  300.2\t   1190")
            out.append(f"SSACC L  {t + 1}")
            out.append(f"SBLINK L {t + 1}")
        if k in blink:
            out.append(f"{t}\t   .\t   .\t    0.0\t...")
            continue
        if k == 220:
            out.append(f"EBLINK L {t0 + 200}\t{t - 1}\t20")
            out.append(f"ESACC L  {t0 + 200}\t{t - 1}\t20\t  .\t  .\t 1400.3\t  300.0\t   0.00\t      0")
            out.append(f"SFIX L   {t}")
        x, y = eye_path(k, 2 * 130 / 0.9, (961, 541), (1400, 300)) if k < 200 else (1400.2 + 0.3 * math.sin(k), 300.1)
        if k >= 146 and k < 200:
            x, y = 1400.0 + 0.4 * math.sin(k), 300.3 - 0.2 * math.cos(k)
        out.append(f"{t}\t{x:7.1f}\t{y:7.1f}\t {1200 + (k % 7):6.1f}\t...")
    out.append(f"EFIX L   {t0 + 220}\t{t0 + n - 1}\t80\t 1400.2\t  300.1\t   1201")
    out.append(f"END\t{t0 + n} \tSAMPLES\tEVENTS\tRES\t  38.02\t  34.86")
    open("eyelink_mono.asc", "w").write("\n".join(out) + "\n")


def eyelink_bino():
    # EyeLink 1000, both eyes at 500 Hz, two recording blocks one second apart.
    out = [PREAMBLE.format(name="bino").rstrip("\n")]
    t0 = 1103442
    out.append(f"MSG\t{t0 - 20} DISPLAY_COORDS 0 0 1279 1023")
    both_missing = {20, 21, 22, 23, 24, 150, 151, 152, 153, 154}  # 10 samples
    right_missing = {60, 61, 62, 170, 171, 172}                    # 6 samples, left eye still there
    k = 0
    for block in range(2):
        start = t0 + block * 1198
        out += [f"MSG\t{start - 2} TRIALID {block + 1}",
                f"START\t{start} \tLEFT\tRIGHT\tSAMPLES\tEVENTS",
                "PRESCALER\t1", "VPRESCALER\t1", "PUPIL\tAREA",
                "EVENTS\tGAZE\tLEFT\tRIGHT\tRATE\t 500.00\tTRACKING\tCR\tFILTER\t2",
                "SAMPLES\tGAZE\tLEFT\tRIGHT\tRATE\t 500.00\tTRACKING\tCR\tFILTER\t2",
                f"SFIX L   {start}", f"SFIX R   {start}"]
        for i in range(100):
            t = start + 2 * i
            x, y = 640 + 0.5 * math.sin(k), 512 + 0.5 * math.cos(k)
            if k in both_missing:
                out.append(f"{t}\t   .\t   .\t    0.0\t   .\t   .\t    0.0\t.....")
            elif k in right_missing:
                out.append(f"{t}\t{x - 1:7.1f}\t{y:7.1f}\t  980.0\t   .\t   .\t    0.0\t.....")
            else:
                out.append(f"{t}\t{x - 1:7.1f}\t{y:7.1f}\t  980.0\t{x + 1:7.1f}\t{y:7.1f}\t  1004.0\t.....")
            k += 1
        out.append(f"EFIX L   {start}\t{start + 198}\t200\t  639.0\t  512.0\t    980")
        out.append(f"EFIX R   {start}\t{start + 198}\t200\t  641.0\t  512.0\t   1004")
        out.append(f"END\t{start + 200} \tSAMPLES\tEVENTS\tRES\t  31.88\t  30.73")
    open("eyelink_bino.asc", "w").write("\n".join(out) + "\n")


def pupil_gaze():
    # Pupil Core, binocular 3d gaze mapper, exported by Pupil Player (raw data exporter).
    cols = ["gaze_timestamp", "world_index", "confidence", "norm_pos_x", "norm_pos_y", "base_data",
            "gaze_point_3d_x", "gaze_point_3d_y", "gaze_point_3d_z",
            "eye_center0_3d_x", "eye_center0_3d_y", "eye_center0_3d_z", "gaze_normal0_x", "gaze_normal0_y", "gaze_normal0_z",
            "eye_center1_3d_x", "eye_center1_3d_y", "eye_center1_3d_z", "gaze_normal1_x", "gaze_normal1_y", "gaze_normal1_z"]
    rows = [",".join(cols)]
    n = 200
    low = set(range(100, 112)) | {30, 31, 150, 151}  # 16 rows below confidence 0.6
    ts = [3422.123400 + k * 0.005 + (0.0001 if k % 2 and k < n - 1 else 0.0) for k in range(n)]
    ts[70], ts[71] = ts[71], ts[70]  # the mapper emits a pair out of order now and then
    for k in range(n):
        t = ts[k]
        conf = 0.21 + 0.02 * (k % 5) if k in low else 0.97 - 0.01 * (k % 3)
        nx, ny = 0.5 + 0.002 * math.sin(k / 3), 0.5 + 0.002 * math.cos(k / 3)
        if k > 120:
            nx, ny = 0.25 + 0.002 * math.sin(k / 3), 0.75 + 0.002 * math.cos(k / 3)
        base = f"{t - 0.0021:.6f}-0 {t - 0.0019:.6f}-1"
        rows.append(",".join([f"{t:.6f}", str(k // 6), f"{conf:.4f}", f"{nx:.6f}", f"{ny:.6f}", base,
                              "-12.3", "8.1", "402.6", "20.1", "14.2", "-20.3", "-0.08", "-0.03", "0.99",
                              "-39.7", "13.8", "-19.1", "0.02", "-0.04", "0.99"]))
    open("gaze_positions.csv", "w").write("\n".join(rows) + "\n")


def pupil_surface():
    cols = ["world_timestamp", "world_index", "gaze_timestamp", "x_norm", "y_norm", "x_scaled", "y_scaled", "on_surf", "confidence"]
    rows = [",".join(cols)]
    n = 100
    off = set(range(40, 50))     # 10 rows off the screen surface
    low = {80, 81, 82, 83, 84}   # 5 rows below confidence 0.6
    for k in range(n):
        t = 512.250000 + k / 120.0
        x, y = (1.08, 0.4) if k in off else (0.5 + 0.001 * k, 0.5)
        conf = 0.3 if k in low else 0.95
        rows.append(",".join([f"{t - 0.004:.6f}", str(k // 4), f"{t:.6f}", f"{x:.5f}", f"{y:.5f}",
                              f"{x * 1920:.2f}", f"{y * 1080:.2f}", "False" if k in off else "True", f"{conf:.2f}"]))
    open("gaze_positions_on_surface_Screen.csv", "w").write("\n".join(rows) + "\n")


def plain_csv():
    rows = ["# gazecast gaze csv: source=hand-made format=csv screen_width_px=1920 screen_height_px=1080 rate_hz=250",
            "t_us,x_px,y_px,valid"]
    invalid = {10, 11, 12, 13, 14}
    for k in range(100):
        t = k * 4000
        if k in invalid:
            rows.append(f"{t},nan,nan,0")
        else:
            rows.append(f"{t},{800 + (k >= 50) * 300 + 0.5 * math.sin(k):.2f},{400.0 + 0.5 * math.cos(k):.2f},1")
    open("plain.csv", "w").write("\n".join(rows) + "\n")


if __name__ == "__main__":
    tobii_pro_lab()
    tobii_studio()
    eyelink_mono()
    eyelink_bino()
    pupil_gaze()
    pupil_surface()
    plain_csv()
