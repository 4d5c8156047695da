/* commands.h — the snell subcommands, each `int sn_cmd_X(argc, argv)` returning the exit status
 * (util.h), argv[0] the command's name. main.c dispatches to them; what they share is in
 * session.h and cmd_util.h, never in another command's file. */
#ifndef SNELL_COMMANDS_H
#define SNELL_COMMANDS_H

int sn_cmd_render(int argc, char **argv);
#ifdef SNELL_WITH_MPI
/* `snell render` as one rank of an MPI job (cmd_render_mpi.c): main.c's choice when an MPI
 * launcher started the process (launcher.h). */
int sn_cmd_render_mpi(int argc, char **argv);
#endif
int sn_cmd_reference(int argc, char **argv);
int sn_cmd_compare(int argc, char **argv);
int sn_cmd_converge(int argc, char **argv);
int sn_cmd_merge(int argc, char **argv);
int sn_cmd_devices(int argc, char **argv);
int sn_cmd_info(int argc, char **argv);

#endif
