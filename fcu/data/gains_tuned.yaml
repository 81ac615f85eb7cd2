# Gain set written by fcu-tune: all 24 entries tuned on the paper plant from 'paper' (seed 1, 8 start(s), maxiter 30, spec paper, 1000 Hz, --tune-q, prefilter on, effort weight 0.01, margin 0.0001)
# Regenerate: fcu-tune --all --plant paper --tune-q --prefilter --starts 8 --seed 1 --out fcu/data/gains_tuned.yaml
# Step metrics, the comparison of the six laws and their robustness: docs/comparison.md (python -m tools.gendocs)
name: tuned
plant: paper
prefilter: true
laws:
  PID:
    roll:
      Kd: 1.7763410020464023
      Ki: 24.60464484122368
      Kp: 116.75760084282207
      deriv_filter_radps: 300.0
    pitch:
      Kd: 1.9592552214865886
      Ki: 41.46175060280225
      Kp: 149.92926126238513
      deriv_filter_radps: 300.0
    yaw:
      Kd: -1.2397489924619671
      Ki: 0.8638991162018511
      Kp: 150.0
      deriv_filter_radps: 250.0
    z:
      Kd: 9.963639721881101
      Ki: -3.5528339323069455e-08
      Kp: 150.0
      deriv_filter_radps: 55.0
  PD:
    roll:
      Kd: 2.384592974157181
      Kp: 142.49421308922228
      deriv_filter_radps: 1000.0
    pitch:
      Kd: 2.4930048070633717
      Kp: 149.99999966145268
      deriv_filter_radps: 1000.0
    yaw:
      Kd: -1.2947355034447188
      Kp: 150.0
      deriv_filter_radps: 300.0
    z:
      Kd: 10.129768191724343
      Kp: 149.9912889864567
      deriv_filter_radps: 60.0
  LQR:
    roll:
      Q_diag:
      - 0.0013953461675888
      - 52660769.79956382
      - 10000000000.0
      R: 1.0
    pitch:
      Q_diag:
      - 0.011423529576319395
      - 486742.93276843714
      - 1.4044289805581882
      R: 1.0
    yaw:
      Q_diag:
      - 5.778651675938541
      - 934869706.6454633
      R: 1.0
    z:
      Q_diag:
      - 233.39454244021857
      - 125686.60145654308
      R: 1.0
  P-LQR:
    roll:
      Kp: 23.914182009712373
      Q_diag:
      - 0.32590300469796235
      - 22457878.084437054
      - 3.1156997288627633
      R: 1.0
    pitch:
      Kp: 93.96304091283803
      Q_diag:
      - 0.00010000262880807604
      - 87805853.29428433
      - 0.0001
      R: 1.0
    yaw:
      Kp: 27.622571590523645
      Q_diag:
      - 3.8762014087958003
      - 744151457.5891527
      R: 1.0
    z:
      Kp: 0.2407004743436573
      Q_diag:
      - 234.1712732888145
      - 125400.68890792363
      R: 1.0
  PD-LQR:
    roll:
      Kd: 2.3847800521569487
      Kp: 142.51924265953366
      Q_diag:
      - 0.02475787667016525
      - 105.0626172552361
      - 0.04065899534006493
      R: 1.0
      deriv_filter_radps: 1000.0
    pitch:
      Kd: 2.4939271225228787
      Kp: 150.0
      Q_diag:
      - 0.28983509769075516
      - 7.197272793040135
      - 2.61447980983388
      R: 1.0
      deriv_filter_radps: 1000.0
    yaw:
      Kd: 0.024321103467745277
      Kp: 10.30474139365189
      Q_diag:
      - 3.1158157902063532
      - 870857098.591535
      R: 1.0
      deriv_filter_radps: 1000.0
    z:
      Kd: 0.6119869304220448
      Kp: -2.319881916004708
      Q_diag:
      - 163.02070149190402
      - 128010.25417458407
      R: 1.0
      deriv_filter_radps: 1000.0
  PD2-LQR:
    roll:
      Kd1: 1.1449531960490307
      Kd2: -0.011271052917442556
      Kp: 43.35132558245934
      Q_diag:
      - 0.1686353830826104
      - 186.79989066022443
      - 1.5420995829627757
      R: 1.0
      deriv_filter_radps: 1000.0
    pitch:
      Kd1: 3.2039690963185037
      Kd2: 0.01640209330549551
      Kp: 120.50796941720917
      Q_diag:
      - 1.1127787782516303
      - 33.09933865912956
      - 0.9219508212234706
      R: 1.0
      deriv_filter_radps: 1000.0
    yaw:
      Kd1: 0.013860331904944267
      Kd2: -1.7560820582961604e-05
      Kp: 20.573528363839923
      Q_diag:
      - 3.8966250263889544
      - 795356035.0339271
      R: 1.0
      deriv_filter_radps: 1000.0
    z:
      Kd1: 0.04914458247455405
      Kd2: -0.012793414394376557
      Kp: -1.7879595865991909
      Q_diag:
      - 196.79131828862862
      - 122397.76983325402
      R: 1.0
      deriv_filter_radps: 1000.0
