/*
 * task_switch_hooks.h: FreeRTOS's task-switch trace hook, for the NMPC task's own cycles
 * (controller_nmpc.c: LOG nmpc.stepCycles without the time other tasks ran while its step was
 * pre-empted).
 *
 * The firmware's FreeRTOSConfig.h (2a18fc2) keeps run-time statistics off (no
 * configGENERATE_RUN_TIME_STATS: no ulTaskGetRunTimeCounter) and, through config.h's trace.h,
 * defines traceTASK_SWITCHED_IN (the incoming task's name to the ITM) but not
 * traceTASK_SWITCHED_OUT, which FreeRTOS.h then makes empty. The hook must be defined where
 * tasks.c is compiled, so the app's Makefile puts `-include` of this header into EXTRA_CFLAGS,
 * which tools/make/oot.mk hands to the firmware's kbuild for every file (its
 * ccflags-y += $(EXTRA_CFLAGS)); no firmware file is changed. At each switch, in
 * vTaskSwitchContext (PendSV), tasks.c then calls nmpcTaskSwitchedOut with pxCurrentTCB, the
 * task leaving the CPU: the time since the switch before is that task's run. Interrupt
 * handlers are not task switches: their cycles stay in the count.
 */
#ifndef CRAZYFLIE_APP_TASK_SWITCH_HOOKS_H
#define CRAZYFLIE_APP_TASK_SWITCH_HOOKS_H

/* controller_nmpc.c; task: the leaving task's handle (its TCB). */
void nmpcTaskSwitchedOut(const void *task);

#define traceTASK_SWITCHED_OUT() nmpcTaskSwitchedOut(pxCurrentTCB)

#endif /* CRAZYFLIE_APP_TASK_SWITCH_HOOKS_H */
