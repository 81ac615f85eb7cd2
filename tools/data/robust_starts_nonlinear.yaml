# Starting points for fcu-tune --robust on the nonlinear plant (--also-from), where the start of
# the --all run (the nonlinear set) ends at a local point that fails a corner:
#   PID pitch: the robust PID roll gains (I_x = I_y: the same axis to first order).
# Every other entry is that of gains_robust_nonlinear.yaml after its --all run.
name: robust_starts
plant: nonlinear
prefilter: true
laws:
  PID:
    roll:
      Kd: 0.10032447555971388
      Ki: 2.408771268144306e-16
      Kp: 0.7783984453308709
      deriv_filter_radps: 200.0
    pitch:
      Kd: 0.10032447555971388
      Ki: 2.408771268144306e-16
      Kp: 0.7783984453308709
      deriv_filter_radps: 200.0
    yaw:
      Kd: 1.5934533056281195
      Ki: 0.05750251050825765
      Kp: 10.810597296432018
      deriv_filter_radps: 200.0
    z:
      Kd: 14.428015256115643
      Ki: 2.2417468393690707e-06
      Kp: 57.318489622550736
      deriv_filter_radps: 200.0
  PD:
    roll:
      Kd: 0.10031991401920748
      Kp: 0.7783880451758312
      deriv_filter_radps: 200.0
    pitch:
      Kd: 0.10031975002055428
      Kp: 0.7783861544932521
      deriv_filter_radps: 200.0
    yaw:
      Kd: 1.53278845784594
      Kp: 10.354344067250256
      deriv_filter_radps: 200.0
    z:
      Kd: 14.42801676369429
      Kp: 57.31849609163773
      deriv_filter_radps: 200.0
  LQR:
    roll:
      Q_diag:
      - 1.6655721470254008
      - 0.013662150959579187
      R: 1.0
    pitch:
      Q_diag:
      - 1.6662651881806387
      - 0.013667860402717646
      R: 1.0
    yaw:
      Q_diag:
      - 79.45501469383709
      - 0.8286739452085496
      R: 1.0
    z:
      Q_diag:
      - 4714.871573890033
      - 118.52410358601338
      R: 1.0
  P-LQR:
    roll:
      Kp: 0.035465124447202116
      Q_diag:
      - 1.5351088397296198
      - 0.01367375656053077
      R: 1.0
    pitch:
      Kp: 0.035465487772200904
      Q_diag:
      - 1.5351411432913487
      - 0.013674176604227017
      R: 1.0
    yaw:
      Kp: 0.7507186572821694
      Q_diag:
      - 64.77426030067537
      - 0.9008078459271129
      R: 1.0
    z:
      Kp: 15.97168207716524
      Q_diag:
      - 2776.576911519326
      - 156.85611198194403
      R: 1.0
  PD-LQR:
    roll:
      Kd: 0.0035209677312934328
      Kp: 0.03691164831955657
      Q_diag:
      - 1.5154173700210738
      - 0.012229841589164257
      R: 1.0
      deriv_filter_radps: 200.0
    pitch:
      Kd: 0.008097881178303706
      Kp: 0.03715696488427599
      Q_diag:
      - 1.5185552032161824
      - 0.011171621369101239
      R: 1.0
      deriv_filter_radps: 200.0
    yaw:
      Kd: 0.12552049249198252
      Kp: 0.7664069492084384
      Q_diag:
      - 76.033642784563
      - 0.6882496557702648
      R: 1.0
      deriv_filter_radps: 200.0
    z:
      Kd: 3.20737327860721
      Kp: 17.320750847832606
      Q_diag:
      - 57164.050896142304
      - 2057.999174980919
      R: 1.0
      deriv_filter_radps: 200.0
  PD2-LQR:
    roll:
      Kd1: 0.008570145154725707
      Kd2: 0.0016436439779472073
      Kp: 0.0364381788274296
      Q_diag:
      - 2.6134750654790153
      - 0.011298921755567886
      R: 1.0
      deriv_filter_radps: 200.0
    pitch:
      Kd1: 0.00857044321700558
      Kd2: 0.0016436636154013625
      Kp: 0.03643815484440126
      Q_diag:
      - 2.6135606025500575
      - 0.011299111380358391
      R: 1.0
      deriv_filter_radps: 200.0
    yaw:
      Kd1: 0.11118190544967106
      Kd2: 0.05660521087330392
      Kp: 0.7690365565197337
      Q_diag:
      - 400.4485282834978
      - 4.791759481196368
      R: 1.0
      deriv_filter_radps: 200.0
    z:
      Kd1: 3.682946447241738
      Kd2: 2.843754451657861
      Kp: -3.429012137946572
      Q_diag:
      - 247884.73074900795
      - 7748.87509249169
      R: 1.0
      deriv_filter_radps: 200.0
