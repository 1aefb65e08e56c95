/* Evaluates the virtual constraints of a generated gait header (gait export --format c-header)
 * so that test_io_export can compare them with libgait. Compiled as C99 with -pedantic -Werror.
 * Usage: eval_outputs S...   prints, for every domain and every s, each output and its
 * derivative; the phase of q = (0.1, 0.2, ...); the LQR gain; values read through named macros. */
#include <stdio.h>
#include <stdlib.h>

#include "gait_table.h"

int main(int argc, char **argv) {
    double q[GAIT_NUM_COORDINATES];
    int d, i, j, a;
    for (j = 0; j < GAIT_NUM_COORDINATES; ++j) q[j] = 0.1 * (double)(j + 1);
    for (d = 0; d < GAIT_NUM_DOMAINS; ++d) {
        const gait_domain_t *domain = &gait_domains[d];
        printf("phase %s %.17g %.17g\n", domain->name, gait_phase(domain, q),
               gait_normalized_phase(domain, gait_phase(domain, q)));
        for (a = 1; a < argc; ++a) {
            const double s = strtod(argv[a], NULL);
            for (i = 0; i < domain->num_outputs; ++i) {
                const double *alpha = domain->alpha + i * (domain->degree + 1);
                printf("output %s %d %.17g %.17g %.17g\n", domain->name, i, s, gait_desired_output(domain, i, s),
                       gait_bezier_derivative(alpha, domain->degree, s));
            }
        }
    }
#ifdef GAIT_HAS_LQR
    for (i = 0; i < GAIT_LQR_NUM_PARAMETERS; ++i)
        for (j = 0; j < GAIT_LQR_NUM_STATES; ++j) printf("gain %d %d %.17g\n", i, j, gait_lqr_gain[i][j]);
#endif
    /* Named access, as a controller would write it. */
    printf("named stance_q_Tor_alpha0 %.17g\n", gait_stance_alpha[GAIT_STANCE_OUTPUT_Q_TOR][0]);
    printf("named stance_theta_plus %.17g\n", gait_stance_theta_range[0]);
    printf("named flight_theta_minus %.17g\n", gait_flight_theta_range[1]);
    printf("named decompression_k_vc %.17g\n", gait_stance_decompression_k_vc);
    printf("named beta_theta_td %.17g\n", gait_event_parameters[GAIT_EVENT_PARAMETER_THETA_TD]);
    printf("named limit_upper_u_LA_sw %.17g\n", gait_limit_upper[GAIT_LIMIT_U_LA_SW]);
    printf("named stance_degree %d\n", GAIT_STANCE_DEGREE);
    return 0;
}
