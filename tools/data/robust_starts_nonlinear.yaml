# Starting points for fcu-tune --robust on the nonlinear plant (--also-from), where the start of
# the --all run (the nonlinear set) ends at a local point that fails a corner:
#   PID roll: the robust PID pitch gains (I_x = I_y: the same axis to first order);
#   PD z and PID z: the state feedback K = (54.52, 13.233) of the robust LQR z entry (an LQR
#   on z is a PD on z and ż: Kp = K1, Kd = K2; Ki 0), which meets all four corners.
# Every other entry is that of gains_robust_nonlinear.yaml after its --all run.
name: robust_starts
plant: nonlinear
prefilter: true
laws:
  PID:
    roll:
      Kd: 0.09896465334307351
      Ki: 5.421214790257121e-06
      Kp: 0.7589745019606549
      deriv_filter_radps: 200.0
    pitch:
      Kd: 0.09896465334307351
      Ki: 5.421214790257121e-06
      Kp: 0.7589745019606549
      deriv_filter_radps: 200.0
    yaw:
      Kd: 1.401364644253587
      Ki: 0.05752492254059203
      Kp: 9.425345704494102
      deriv_filter_radps: 200.0
    z:
      Kd: 13.233123140335165
      Ki: 0.0
      Kp: 54.51995550734116
      deriv_filter_radps: 200.0
  PD:
    roll:
      Kd: 0.09588703760610381
      Kp: 0.7419450927363942
      deriv_filter_radps: 200.0
    pitch:
      Kd: 0.09659272648941025
      Kp: 0.7468964853853014
      deriv_filter_radps: 200.0
    yaw:
      Kd: 1.4005209202796707
      Kp: 9.42165013674556
      deriv_filter_radps: 200.0
    z:
      Kd: 13.233123140335165
      Kp: 54.51995550734116
      deriv_filter_radps: 200.0
  LQR:
    roll:
      Q_diag:
      - 1.6193439511152075
      - 0.013049643544035457
      R: 1.0
    pitch:
      Q_diag:
      - 1.6199970939618962
      - 0.013056556832340041
      R: 1.0
    yaw:
      Q_diag:
      - 80.43578224944922
      - 0.9059957440996871
      R: 1.0
    z:
      Q_diag:
      - 2972.4255485224526
      - 44.267654829655235
      R: 1.0
  P-LQR:
    roll:
      Kp: 0.035444823168298716
      Q_diag:
      - 1.5337100077298482
      - 0.013408702551772992
      R: 1.0
    pitch:
      Kp: 0.035444829489263065
      Q_diag:
      - 1.533710444866051
      - 0.013408712181624536
      R: 1.0
    yaw:
      Kp: 0.7549664165751228
      Q_diag:
      - 67.02549666788173
      - 0.9948481570839105
      R: 1.0
    z:
      Kp: -0.1772944068865519
      Q_diag:
      - 3002.933162889563
      - 44.930323819186945
      R: 1.0
  PD-LQR:
    roll:
      Kd: -0.24317277494152081
      Kp: 0.009892406705463099
      Q_diag:
      - 2.7002782533685976
      - 0.14553826875585674
      R: 1.0
      deriv_filter_radps: 200.0
    pitch:
      Kd: -0.13190043778524366
      Kp: -0.00473819166005275
      Q_diag:
      - 2.619155227602918
      - 0.07266311479496822
      R: 1.0
      deriv_filter_radps: 200.0
    yaw:
      Kd: 0.12384591383179205
      Kp: 0.7650056794055847
      Q_diag:
      - 64.60648272474396
      - 0.5903648798682143
      R: 1.0
      deriv_filter_radps: 200.0
    z:
      Kd: -7.417248607868324
      Kp: -34.64407657154826
      Q_diag:
      - 8822.836862015283
      - 243.91533088002944
      R: 1.0
      deriv_filter_radps: 200.0
  PD2-LQR:
    roll:
      Kd1: 0.00861532962223004
      Kd2: 0.0016102985465202503
      Kp: 0.036456573155358614
      Q_diag:
      - 2.673259756475845
      - 0.01096460404682223
      R: 1.0
      deriv_filter_radps: 200.0
    pitch:
      Kd1: 0.008615710740446883
      Kd2: 0.001610275020914142
      Kp: 0.03645654913538899
      Q_diag:
      - 2.673324534413291
      - 0.01096446110229876
      R: 1.0
      deriv_filter_radps: 200.0
    yaw:
      Kd1: 0.11100052171869938
      Kd2: 0.03880069426199454
      Kp: 0.7545950286574659
      Q_diag:
      - 240.06128913728466
      - 2.9076726277961478
      R: 1.0
      deriv_filter_radps: 200.0
    z:
      Kd1: 2.441080910127448
      Kd2: 0.5645700486906053
      Kp: 17.298895113663484
      Q_diag:
      - 12673.332569262764
      - 392.0497156030376
      R: 1.0
      deriv_filter_radps: 200.0
